"""handtrack.imaging: raw Bayer mosaics to colour, and sub-pixel sampling.

Modules (import them directly; nothing is imported here):

- :mod:`handtrack.imaging.bayer`: mosaic / demosaic, the report's anisotropic
  reconstruction (section 2.2), sampling the raw mosaic at real-valued pixel
  coordinates and remapping it through undistortion maps in one step.
- :mod:`handtrack.imaging.sampling`: bilinear sampling of grey/colour images.
"""
