"""Live streaming: frame sources, robot self-filter, incremental hulls, publishing.

    source (recorded / synthetic / camera) -> ingest -> robot self-filter -> filters
        -> incremental segmentation (tracked objects and support plane) -> publish

Modules: `sources` (timestamped frames behind one iterator interface), `render`
(capsule ray casting and the synthetic live scene with the JACO arm), `selffilter`
(MoveIt-style robot self-filter on the depth image), `plane` (tracked support plane),
`incremental` (hull reuse for unchanged objects), `pipeline` (the per-frame step and
the process pipeline), `record` (recording what was published). Nothing heavy is
imported here, so `kinect2hull --help` stays fast.
"""
