"""A training vector env saved whole, to be taken up exactly where it stopped.

Plain pickling gets two things wrong. The native env keeps numpy views into its own
buffers (its masks, its heat model's terms), and pickle writes a view as an array of its
own, so that a copy's buffer and its views part and the copy drifts from the original at
its next reset; here a view is written as a view of its base, which pickle writes once.
And SB3's vector-env wrappers keep their class's members in an attribute (which does not
pickle) and look up unknown attributes in the env they wrap (which recurses before an
unpickled wrapper has one); here a wrapper is written as its class and its other
attributes, and rebuilt without its ``__init__``.
"""

import inspect
import io
import pickle

import numpy as np

from .residual import residual_vec_env_class


def dumps_vec_env(venv):
    """``venv`` (an SB3 VecEnv, wrappers and all) as bytes that :func:`loads_vec_env` takes up exactly."""
    buffer = io.BytesIO()
    _EnvPickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(venv)
    return buffer.getvalue()


def loads_vec_env(data):
    return pickle.loads(data)


def _view_of(base, offset, shape, strides, dtype, writeable):
    view = np.ndarray(shape, dtype, buffer=base, offset=offset, strides=strides)
    view.flags.writeable = writeable
    return view


def _wrapper(cls, state):
    wrapper = cls.__new__(cls)
    wrapper.__dict__.update(state)
    wrapper.class_attributes = dict(inspect.getmembers(cls))
    return wrapper


def _residual_class():
    return residual_vec_env_class()


class _EnvPickler(pickle.Pickler):
    def reducer_override(self, obj):
        from stable_baselines3.common.vec_env import VecEnvWrapper

        if type(obj) is np.ndarray and isinstance(obj.base, np.ndarray):
            offset = obj.__array_interface__["data"][0] - obj.base.__array_interface__["data"][0]
            return _view_of, (obj.base, offset, obj.shape, obj.strides, obj.dtype, obj.flags.writeable)
        if isinstance(obj, VecEnvWrapper):
            state = {name: value for name, value in vars(obj).items() if name != "class_attributes"}
            return _wrapper, (type(obj), state)
        if obj is residual_vec_env_class():  # made on first use, so not found by its name
            return _residual_class, ()
        return NotImplemented
