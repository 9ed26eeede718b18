"""Scenes on mujoco.mjx with brax's environment interface."""

import contextlib
import io

# mujoco.mjx prints a notice on import when its optional warp backend is absent; we use the
# JAX backend, so the notice is noise.
with contextlib.redirect_stdout(io.StringIO()):
    import brax.envs.base  # noqa: F401
    from mujoco import mjx  # noqa: F401
