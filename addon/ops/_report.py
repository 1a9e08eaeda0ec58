"""How every operator ends on bad input: an error report, CANCELLED, the scene unchanged."""
import hyvol

#: What bad input raises: reported in one line, never as a traceback.
EXPECTED = (hyvol.HyvolError, OSError, MemoryError)


def report(op, e) -> None:
    """``e`` (one of EXPECTED) as the operator's one-line error report."""
    if isinstance(e, MemoryError):
        op.report({"ERROR"}, "out of memory")
    elif isinstance(e, OSError) and not isinstance(e, hyvol.HyvolError):
        where = f": {e.filename}" if getattr(e, "filename", None) else ""
        op.report({"ERROR"}, f"{e.strerror or e}{where}")
    else:
        op.report({"ERROR"}, str(e))


def guarded(op, fn):
    """Run ``fn()``; a hyvol or file error becomes a one-line error report and CANCELLED.

    The api functions check and load before they touch the scene, so a failure leaves
    it as it was.
    """
    try:
        return fn()
    except EXPECTED as e:
        report(op, e)
    return None
