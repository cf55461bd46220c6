"""The batch command, by role: ``args`` (the command line), ``discover`` (which takes, where
their outputs go, what is refused before anything runs), ``bvh_takes`` (BVH in, BVH out,
without Blender), ``plot`` (the --plot pictures) and ``jobs`` (one take from start to finish,
and running many, in worker processes or one after another). ``mocap_clean.cli`` puts them
together. Takes that need Blender (FBX, .blend) go to the cleaner that ``mocap_clean.blender``
registers here (``jobs.register_blender_cleaner``): this package never imports Blender code.
"""
