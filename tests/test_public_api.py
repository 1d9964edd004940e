"""The short public API of leonid_core: lazy (cheap import), complete, and the README example runs."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

import leonid_core

ROOT = Path(__file__).resolve().parents[1]


def test_import_is_cheap_and_imports_nothing_heavy():
    code = ("import sys, leonid_core; heavy = [m for m in ('numpy', 'pandas', 'pymsis', 'sgp4', 'prefect') "
            "if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("name", leonid_core.__all__)
def test_every_public_name_resolves_to_its_module_object(name):
    import importlib

    obj = getattr(leonid_core, name)
    assert obj is getattr(importlib.import_module(leonid_core._API[name]), name)
    assert name in dir(leonid_core)


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no_such_thing"):
        leonid_core.no_such_thing  # noqa: B018


def test_readme_library_example_runs():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"As a library.*?```python\n(.*?)```", text, re.S).group(1)
    ns: dict = {}
    exec(compile(block, "README.md", "exec"), ns)  # noqa: S102 - the documented example itself
    res = ns["res"]
    assert res.status[0] == "max_duration" and res.deorbit_mjd.shape == (1,)
    assert 6860 < float(res.final_a_km[0]) < 6900  # ~45 km of decay in a year at F10.7 = 180
    # 2020 was the solar minimum (observed F10.7 ~ 70 sfu): a few km only
    a0 = 6378.137 + 550.0
    assert res.final_a_km[0] < ns["res_obs"].final_a_km[0] < a0 - 1.0
