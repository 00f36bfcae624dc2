"""kinect2hull: depth frames to convex hulls, distances and velocity constraints."""

__version__ = "0.1.0"
