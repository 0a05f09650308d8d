"""Bad input gives a clear one-line error (InputError in Python, exit status 2 in the CLI)."""

import math

import pytest

import hydroservo as hs

DESIGN_A = {"K1": 5.882, "T1": 0.2499, "T2": 0.02863, "K3": 457.3, "Lm": 0.002301}


def test_unknown_key():
    with pytest.raises(hs.InputError, match="unknown key 'K9'"):
        hs.evaluate({**DESIGN_A, "K9": 1.0})


@pytest.mark.parametrize("key", list(DESIGN_A))
def test_missing_key(key):
    design = {k: v for k, v in DESIGN_A.items() if k != key}
    with pytest.raises(hs.InputError, match=f"missing key '{key}'"):
        hs.evaluate(design)


@pytest.mark.parametrize("key", ["T1", "T2", "K1"])
@pytest.mark.parametrize("value", [0.0, -0.1, math.nan, math.inf])
def test_non_positive_or_non_finite_design_values(key, value):
    with pytest.raises(hs.InputError, match=f"key '{key}'"):
        hs.evaluate({**DESIGN_A, key: value})


@pytest.mark.parametrize("key", ["JM", "JL", "Trf", "TV", "V", "B", "KG"])
def test_non_positive_machine_values(tmp_path, key):
    text = (hs.io.files.resolve("paper", "machines")).read_text()
    path = tmp_path / "bad.toml"
    path.write_text(text + f"\n[x]\n{key} = -1.0\n")
    with pytest.raises(hs.InputError, match=rf"bad.toml \[x axis\]: key '{key}'"):
        hs.load_machine(path)


def test_nan_in_machine_file(tmp_path):
    text = (hs.io.files.resolve("paper", "machines")).read_text().replace("TF = 20.0", "TF = nan")
    path = tmp_path / "nan.toml"
    path.write_text(text)
    with pytest.raises(hs.InputError, match="key 'TF'"):
        hs.load_machine(path)


def test_malformed_toml_names_the_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("K1 = 5.882\nT1 = = 0.2\n")
    with pytest.raises(hs.InputError, match=r"broken.toml: malformed TOML.*line 2"):
        hs.load_design(path)


def test_unknown_name():
    with pytest.raises(hs.InputError, match="not a shipped design name"):
        hs.load_design("Z")


def test_bad_time_step():
    with pytest.raises(hs.InputError, match="dt"):
        hs.evaluate("A", dt=-1e-4)


def test_bad_contour_arc(tmp_path):
    path = tmp_path / "arc.toml"
    path.write_text(
        'feed_in_per_min = 24\nstart = [0, 0]\n[[segments]]\ntype = "arc"\n'
        'end = [1, 0]\ncenter = [0.2, 0]\ndirection = "cw"\n'
    )
    with pytest.raises(hs.InputError, match="radius does not fit"):
        hs.load_contour(path)
