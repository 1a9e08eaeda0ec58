"""How every operator ends on bad input: an error report, CANCELLED, the scene unchanged."""
import hyvol


def guarded(op, fn):
    """Run ``fn()``; a hyvol or file error becomes a one-line error report and CANCELLED.

    The api functions check and load before they touch the scene, so a failure leaves
    it as it was.
    """
    try:
        return fn()
    except hyvol.HyvolError as e:
        op.report({"ERROR"}, str(e))
    except OSError as e:
        where = f": {e.filename}" if getattr(e, "filename", None) else ""
        op.report({"ERROR"}, f"{e.strerror or e}{where}")
    except MemoryError:
        op.report({"ERROR"}, "out of memory")
    return None
