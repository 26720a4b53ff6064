"""``rrbot view``: the RRBot in 3D with live plots in a local web page.

:mod:`.cli` (the subcommand, light to import), :mod:`.server` (stdlib HTTP +
Server-Sent Events), :mod:`.sources` (runs made here, runs read from files),
:mod:`.ros_source` (a live ROS graph), :mod:`.scene` (the URDF as the page
draws it), :mod:`.trace` (a run as the page draws it), :mod:`.results`
(finding runs in a folder). The page itself is ``static/`` (three.js 0.187.0
vendored in ``static/three``).
"""
