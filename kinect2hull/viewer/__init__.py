"""The browser viewer of `kinect2hull view OUT` (viser): `content` reads a result
folder, `app` draws it, serves it on 127.0.0.1 and exports self-contained recordings."""
