"""Perception commands: synth, ingest, filter, segment, export, scan-to-hulls, run."""

from __future__ import annotations
