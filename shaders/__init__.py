"""GLSL shaders, loaded through importlib.resources."""
