"""VTK's CPU ray caster (``vtkFixedPointVolumeRayCastMapper``) set up as a scientist would for
hyvol's scene: the same voxels, spacing, camera, image size and TF, unshaded, linear
interpolation, sample distance = hyvol's step, offscreen. It is VTK's own integral (its
samples start half a voxel in, where the voxel centres are, and it composites in fixed point
into an 8-bit picture), so it is compared with hyvol through the float64 reference, not
pixel for pixel."""
from __future__ import annotations

import time

import numpy as np


def available() -> bool:
    try:
        import vtkmodules.vtkRenderingVolume  # noqa: F401
    except ImportError:
        return False
    return True


class VtkPeer:
    def __init__(self, volume, tf, camera, step: float = 1.0):
        from vtkmodules.util import numpy_support
        from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPiecewiseFunction
        from vtkmodules.vtkRenderingCore import (vtkColorTransferFunction, vtkRenderer, vtkRenderWindow, vtkVolume,
                                                 vtkVolumeProperty)
        from vtkmodules.vtkRenderingVolume import vtkFixedPointVolumeRayCastMapper
        import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (the window's factory)
        import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401

        nx, ny, nz = volume.dims
        sp = [float(s) for s in volume.spacing]
        image = vtkImageData()
        image.SetDimensions(nx, ny, nz)
        image.SetSpacing(*sp)
        image.SetOrigin(*(0.5 * s for s in sp))     # a voxel's value sits at its cell's centre
        self._scalars = np.ascontiguousarray(volume.data).ravel()   # x fastest: VTK's point order
        image.GetPointData().SetScalars(numpy_support.numpy_to_vtk(self._scalars, deep=0))

        vmin, vmax = tf.range
        centres = vmin + (np.arange(tf.n) + 0.5) / tf.n * (vmax - vmin)
        colour, opacity = vtkColorTransferFunction(), vtkPiecewiseFunction()
        for v, (r, g, b, a) in zip(centres, np.asarray(tf.rgba, np.float64)):
            colour.AddRGBPoint(float(v), float(r), float(g), float(b))
            opacity.AddPoint(float(v), float(a))
        colour.ClampingOn()
        opacity.ClampingOn()
        prop = vtkVolumeProperty()
        prop.SetColor(colour)
        prop.SetScalarOpacity(opacity)
        prop.SetScalarOpacityUnitDistance(min(sp))   # DESIGN.md §3: alpha per step of one voxel
        prop.SetInterpolationTypeToLinear()
        prop.ShadeOff()

        mapper = vtkFixedPointVolumeRayCastMapper()
        mapper.SetInputData(image)
        mapper.SetAutoAdjustSampleDistances(0)
        mapper.SetLockSampleDistanceToInputSpacing(0)
        mapper.SetSampleDistance(float(step) * min(sp))
        mapper.SetInteractiveSampleDistance(float(step) * min(sp))
        mapper.SetImageSampleDistance(1.0)
        vol = vtkVolume()
        vol.SetMapper(mapper)
        vol.SetProperty(prop)

        self.ren = vtkRenderer()
        self.ren.AddVolume(vol)
        self.ren.SetBackground(0.0, 0.0, 0.0)
        c = self.ren.GetActiveCamera()
        c.SetPosition(*camera.eye)
        c.SetFocalPoint(*camera.center)
        c.SetViewUp(*camera.up)
        if camera.projection == "orthographic":
            c.ParallelProjectionOn()
            c.SetParallelScale(0.5 * camera.ortho_height)
        else:
            c.SetViewAngle(camera.fovy_deg)
        self.ren.ResetCameraClippingRange()
        self.win = vtkRenderWindow()
        self.win.SetOffScreenRendering(1)
        self.win.SetSize(camera.width, camera.height)
        self.win.AddRenderer(self.ren)
        self.threads = mapper.GetNumberOfThreads()
        self._keep = (image, colour, opacity, prop, mapper, vol)

    def frame_ms(self) -> float:
        """One full cast of the volume, timed (the camera is marked changed so nothing is reused)."""
        self.ren.GetActiveCamera().Modified()
        t = time.perf_counter()
        self.win.Render()
        return (time.perf_counter() - t) * 1e3

    def picture(self) -> np.ndarray:
        """The last frame as float RGB in [0, 1], row 0 on top: premultiplied colour over black."""
        from vtkmodules.util import numpy_support
        from vtkmodules.vtkRenderingCore import vtkWindowToImageFilter
        grab = vtkWindowToImageFilter()
        grab.SetInput(self.win)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        out = grab.GetOutput()
        w, h, _ = out.GetDimensions()
        rgb = numpy_support.vtk_to_numpy(out.GetPointData().GetScalars()).reshape(h, w, 3)
        return rgb[::-1].astype(np.float32) / 255.0
