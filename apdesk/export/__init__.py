"""Stereo products: normal-case pairs, anaglyphs, reports. Plain functions, no Qt."""
