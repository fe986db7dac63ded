"""Controller posts: each module defines ``POST``, a :class:`cam.gcode.post.Post`."""
