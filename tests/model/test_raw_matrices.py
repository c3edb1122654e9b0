"""Bad raw matrices stop `assemble` with an error naming the file and the matrix; nothing is written."""

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.io import loadmat, savemat

from pipeline.config import compose_config
from pipeline.io.errors import InputError
from pipeline.io.raw_matrices import MATRIX_SPEC, load_raw_matrices, save_raw_matrices, spec_markdown
from pipeline.model import assemble


def _write_variant(source, target, change):
    data = {k: v for k, v in loadmat(source).items() if not k.startswith("__")}
    change(data)
    savemat(target, data)
    return target


def _drop(name):
    return lambda d: d.pop(name)


def _set(name, fn):
    def change(d):
        d[name] = fn(np.array(d[name]))
    return change


def _nan(a):
    a = a.astype(complex if np.iscomplexobj(a) else float)
    a.flat[3] = np.nan
    return a


def _asymmetric(a):
    a = a.copy()
    a[0, 1] += 0.1 * np.abs(a).max()
    return a


def _indefinite(a):
    a = a.copy()
    a[0, 0] = -abs(a).max()
    return a


CASES = [
    ("missing Kff", _drop("Kff"), "Kff", "missing"),
    ("wrong shape PHIgf", _set("PHIgf", lambda a: a[:, :-1]), "PHIgf", "shape"),
    ("NaN in Qjj", _set("Qjj", _nan), "Qjj", "NaN"),
    ("Inf in Tsg", _set("Tsg", lambda a: np.where(np.arange(a.size).reshape(a.shape) == 0, np.inf, a)), "Tsg", "NaN or Inf"),
    ("non-symmetric Mff", _set("Mff", _asymmetric), "Mff", "symmetric"),
    ("indefinite Kff", _set("Kff", _indefinite), "Kff", "semi-definite"),
    ("k table not increasing", _set("kred", lambda a: a.ravel()[::-1].copy()), "kred", "increasing"),
]


@pytest.mark.parametrize("label, change, matrix, words", CASES, ids=[c[0] for c in CASES])
def test_bad_raw_matrices_stop_assemble_and_write_nothing(coarse_raw_file, tmp_path, label, change, matrix, words):
    bad = _write_variant(coarse_raw_file, tmp_path / "bad.mat", change)
    cfg = compose_config()
    cfg = OmegaConf.merge(cfg, {"model": {"source": "file"}, "paths": {"raw_matrices": str(bad), "models": str(tmp_path / "models"),
                                          "metrics": str(tmp_path / "metrics"), "plots": str(tmp_path / "plots")}})
    with pytest.raises(InputError) as err:
        assemble.run(cfg)
    message = str(err.value)
    assert str(bad) in message and f"'{matrix}'" in message and words in message
    assert not (tmp_path / "models").exists() and not (tmp_path / "metrics").exists()
    assert not (tmp_path / "plots").exists()


def test_good_file_loads_with_every_required_matrix(coarse_raw_file):
    raw = load_raw_matrices(coarse_raw_file)
    for name, spec in MATRIX_SPEC.items():
        if spec.required:
            assert name in raw.m
    assert raw.n_modes == 15 and raw["Qjj"].dtype == complex


def test_format_documentation_lists_every_matrix():
    table = spec_markdown()
    for name in MATRIX_SPEC:
        assert f"`{name}`" in table


def test_the_same_matrices_give_the_same_file_bytes(coarse_raw, tmp_path):
    import time

    matrices = dict(coarse_raw.m)
    first, second = tmp_path / "a.mat", tmp_path / "b.mat"
    save_raw_matrices(matrices, first, {"wing": "coarse"})
    time.sleep(1.1)  # scipy's header timestamp has one-second resolution
    save_raw_matrices(matrices, second, {"wing": "coarse"})
    assert first.read_bytes() == second.read_bytes()
    assert load_raw_matrices(second)["Kff"].shape == coarse_raw["Kff"].shape
