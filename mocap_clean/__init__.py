"""mocap_clean: clean the hip (root) trajectory of optical motion-capture takes.

The numerical core (:mod:`mocap_clean.core`) needs only numpy and PyWavelets. Blender code lives
in :mod:`mocap_clean.blender` and is imported only when Blender registers the extension, so
``import mocap_clean`` works without ``bpy``.
"""

__version__ = "0.1.0"


def register() -> None:
    """Register the Blender extension (called by Blender)."""
    from .blender import register as _register

    _register()


def unregister() -> None:
    """Unregister the Blender extension (called by Blender)."""
    from .blender import unregister as _unregister

    _unregister()
