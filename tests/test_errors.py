"""The error hierarchy: one root, and every message on one line."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from scara.errors import ScaraError

from scara import errors

CLASSES = [c for _, c in inspect.getmembers(errors, inspect.isclass) if issubclass(c, ScaraError)]


def _make(cls: type[ScaraError], message: str) -> ScaraError:
    if cls is errors.FrameNotFoundError:
        return cls(message, ["universe", "flange"])
    return cls(message)


def test_every_error_class_of_the_package_derives_from_scara_error() -> None:
    public = [
        c for _, c in inspect.getmembers(errors, inspect.isclass) if c.__module__ == errors.__name__
    ]
    assert len(public) >= 10 and all(issubclass(c, ScaraError) for c in public)


@pytest.mark.parametrize("cls", CLASSES, ids=[c.__name__ for c in CLASSES])
def test_message_with_an_array_repr_reads_as_one_line(cls: type[ScaraError]) -> None:
    exc = _make(cls, f"kp must be a vector, got {np.eye(4)!r}\n  (see the docs)")
    text = str(exc)
    assert "\n" not in text and "  " not in text
    if cls is not errors.FrameNotFoundError:  # that one quotes the name with repr()
        assert "kp must be a vector, got array([[1., 0., 0., 0.], [0., 1., 0., 0.]," in text
        assert text.endswith("(see the docs)")


def test_error_data_survive_the_folding() -> None:
    exc = errors.UrdfError("lower\n1.0 >= upper 0.5", path="arm.urdf")
    assert str(exc) == "arm.urdf: lower 1.0 >= upper 0.5" and exc.path == "arm.urdf"
    nf = errors.FrameNotFoundError("tool", ["universe", "flange"])
    assert nf.valid == ["universe", "flange"] and "valid frames: universe, flange" in str(nf)
