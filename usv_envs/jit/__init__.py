"""The numba boundary: the decorators every compiled function of the package uses
(:mod:`usv_envs.jit.boundary`), the fast internals that only :mod:`usv_envs.jit.fast`
touches, and the cache key (:mod:`usv_envs.jit.base`)."""
