"""pushaff.data.dataset: the layout datagen writes is the schema; the reader's errors name the
file."""

import pickle
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from datagen.generate import generate
from pushaff.data.dataset import (
    FORMAT_VERSION,
    PER_SAMPLE,
    SPLITS,
    DatasetError,
    DatasetReader,
    chunk_shape,
    dims_of,
    layout,
    layout_errors,
)
from training.data import AffordanceDataset, DataError

ROOT = Path(__file__).resolve().parents[2]
IMAGES_ONLY = ["progress=false", "n_train=2", "n_val=1", "n_test=1", "contacts.n=0",
               "+sim.world.image_width=48", "+sim.world.image_height=32", "topdown.size=40",
               "storage.compression=lzf"]


@pytest.fixture(scope="module")
def images_only(tmp_path_factory) -> Path:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("datagen", overrides=[*IMAGES_ONLY,
                                            f"output_dir={tmp_path_factory.mktemp('img')}"])
    return generate(cfg)


@pytest.mark.parametrize("which, dims, chunk, comp", [
    ("tiny_dataset", dict(H=64, W=64, T=100, K=4), 16, "gzip"),
    ("images_only", dict(H=32, W=48, T=40, K=0), 16, "lzf"),
])
def test_generated_layout_is_the_schema(which, dims, chunk, comp, request):
    path = request.getfixturevalue(which)
    want = layout(height=dims["H"], width=dims["W"], topdown=dims["T"], contacts=dims["K"])
    with h5py.File(path, "r") as f:
        assert f.attrs["format_version"] == FORMAT_VERSION
        assert dims_of(f) == dims
        assert list(f["samples"].attrs["datasets"]) == [a.name for a in PER_SAMPLE] == list(want)
        for a in PER_SAMPLE:
            ds = f[a.name]
            assert ds.shape[1:] == want[a.name][0] == a.resolve(dims), a.name
            assert ds.dtype == np.dtype(a.dtype), a.name
            assert ds.maxshape == (None, *ds.shape[1:]), a.name
            assert ds.compression == comp and ds.shuffle, a.name
            if all(ds.shape[1:]):
                assert ds.chunks == chunk_shape(ds.shape[1:], chunk), a.name
            else:  # a 0-size contact axis: h5py's own chunks
                assert a.contacts and ds.chunks is not None
            for k, v in a.attrs.items():
                assert ds.attrs[k] == v
        assert [s for s in SPLITS if f"splits/{s}" in f] == list(SPLITS)
        assert layout_errors(f) == []
    assert DatasetReader(path).splits() == list(SPLITS)


def test_reader_reads_lazily_per_process(tiny_dataset):
    r = DatasetReader(tiny_dataset, ("samples/rgb", "splits/train"), chunk_cache_mb=1)
    assert r._f is None  # nothing held until a read
    rows = r.split_rows("train")
    with h5py.File(tiny_dataset, "r") as f:
        np.testing.assert_array_equal(rows, f["splits/train"][:])
        np.testing.assert_array_equal(r.read("contacts/motion", int(rows[1])),
                                      f["samples/contacts/motion"][int(rows[1])])
    assert r.array("rgb") is r.array("rgb")  # the handle is kept
    copy = pickle.loads(pickle.dumps(r))  # as into a DataLoader worker: no open handle
    assert copy._f is None and copy.read("mass", 0) == r.read("mass", 0)
    r.close()
    with pytest.raises(DatasetError, match="splits/nope"):
        r.split_rows("nope")


def test_missing_array_error_names_file_and_array(tiny_dataset, tmp_path):
    bad = tmp_path / "no_motion.h5"
    shutil.copy(tiny_dataset, bad)
    with h5py.File(bad, "r+") as f:
        del f["samples/contacts/motion"]
        assert "dataset 'samples/contacts/motion' missing" in layout_errors(f)
    with pytest.raises(DatasetError, match=rf"{bad}: no 'samples/contacts/motion'"):
        DatasetReader(bad, [a.name for a in PER_SAMPLE])
    with pytest.raises(DataError, match=rf"{bad}: no 'samples/contacts/motion'"):
        AffordanceDataset(bad, "train")
    with h5py.File(bad, "r+") as f:
        f.attrs["format_version"] = FORMAT_VERSION + 1
    with pytest.raises(DatasetError, match=rf"{bad}: format_version {FORMAT_VERSION + 1}"):
        DatasetReader(bad)

