"""handtrack.render: seeing the result (report 5.1).

Modules (import them directly; nothing is imported here):

* :mod:`~handtrack.render.surface` - marching cubes of the model's distance: what the fit sees;
* :mod:`~handtrack.render.ellipsoids` - the fast display: ellipsoid meshes, exact projected
  outlines in a camera image, the skeleton, an orthographic 3D view;
* :mod:`~handtrack.render.html` - the offline interactive page (plotly);
* :mod:`~handtrack.render.video` - overlay frames and their MP4 / GIF;
* :mod:`~handtrack.render.plots` - the tracking plot over time;
* :mod:`~handtrack.render.bvh` - BVH export, a BVH reader and its forward kinematics;
* :mod:`~handtrack.render.results` - reading a tracker's output folder;
* :mod:`~handtrack.render.view` - ``handtrack view``: all of the above from ``OUT/``.
"""
