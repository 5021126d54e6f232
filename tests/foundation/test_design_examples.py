"""The Hermite integrator and the Hernquist profile of docs/design.md work as shown, and
the docs name files that exist.

Each example is taken from the document itself, imported as a module of the package its
registry line names and registered; the config then accepts it with no other edit. (The
AREPO reader of the same document is run by tests/extract/readers/test_registry.py.)
AMUSE's Hermite is not needed: the config, not the code, is what is checked here. The
examples are imported and registered under throw-away names ("test-hermite-example"),
so that the real module, once added, takes its own name without a clash.
"""

import importlib
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from dcaf_extract.constants import G_PC_KMS2_PER_MSUN as G
from dcaf_sim.config import RunConfig
from dcaf_sim.gas import PROFILES
from dcaf_sim.integrators import INTEGRATORS

DESIGN = Path(__file__).resolve().parents[2] / "docs" / "design.md"


def _example(marker):
    """The first ```python block after ``marker`` in docs/design.md."""
    text = DESIGN.read_text()
    assert marker in text, f"docs/design.md has no {marker!r}"
    block = re.search(r"```python\n(.*?)```", text.split(marker, 1)[1], re.S)
    return block.group(1)


def _registry_line(name):
    """The registry line docs/design.md gives for ``name``: its "module:Class"."""
    found = re.search(rf'`"{name}": "([\w.]+):(\w+)"`', DESIGN.read_text())
    assert found, f"docs/design.md shows no registry line for {name!r}"
    return found.group(1), found.group(2)


@pytest.fixture
def example_module(tmp_path, monkeypatch):
    """Write an example as a module of the package its registry line names, under a
    throw-away module name; import it and return its class renamed to ``test-NAME-example``."""
    made = []

    def make(marker, name):
        module, cls = _registry_line(name)
        module = f"{module.rpartition('.')[0]}.test_{name}_example"
        path = tmp_path.joinpath(*module.split(".")).with_suffix(".py")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(_example(marker))
        # the example is a module of the package: import it from the package's path
        package = importlib.import_module(module.rpartition(".")[0])
        monkeypatch.setattr(package, "__path__", [*package.__path__, str(path.parent)])
        made.append(module)
        example = getattr(importlib.import_module(module), cls)
        assert example.name == name  # as the document shows it
        return type(example.__name__, (example,), {"name": f"test-{name}-example"})

    yield make
    for module in made:
        sys.modules.pop(module, None)
        package, _, name = module.rpartition(".")
        vars(sys.modules[package]).pop(name, None)


def _config(gas=None, run=None):
    return {
        "gas": gas or {"law": "static", "M0": 800.0, "R_pl0": 0.5, "t_ge": 1.0},
        "stars": {"start": "gradual", "n_stars": 20, "imf": "equal"},
        "run": {"t_end": 1.0, "seed": 3, **(run or {})},
    }


def test_the_hermite_example_is_an_integrator_the_config_takes(example_module):
    hermite = example_module("**An integrator**", "hermite")
    name = hermite.name
    assert hermite.interface_module.endswith("hermite.interface")
    assert hermite.distribution == "amuse-hermite"
    with INTEGRATORS.registered(name, hermite):
        cfg = RunConfig.from_dict(_config(run={"integrator": name, "dt_param": 0.01}))
        assert cfg.run.integrator == name
        assert cfg.run.options == {"softening": 0.005, "dt_param": 0.01}
        default = RunConfig.from_dict(_config(run={"integrator": name}))
        assert default.run.options["dt_param"] == 0.03  # its own default, AMUSE's
        with pytest.raises(ValueError, match="dt_param"):
            RunConfig.from_dict(_config(run={"integrator": "ph4", "dt_param": 0.01}))
        with pytest.raises(ValueError, match="dt_param"):
            RunConfig.from_dict(_config(run={"integrator": name, "dt_param": -1.0}))
    with pytest.raises(ValueError, match="integrator"):
        RunConfig.from_dict(_config(run={"integrator": name}))


def test_the_hernquist_example_is_a_profile_the_config_takes(example_module, rng):
    hernquist = example_module("**A gas profile**", "hernquist")
    with PROFILES.registered(hernquist.name, hernquist):
        gas = {"law": "static", "profile": hernquist.name, "M0": 800.0, "R_pl0": 0.5, "t_ge": 1.0}
        bg = RunConfig.from_dict(_config(gas)).gas.background
        pos = rng.normal(size=(50, 3))
        r = np.linalg.norm(pos, axis=1)
        np.testing.assert_allclose(bg.potential(pos, 0.2), -G * 800.0 / (r + 0.5), rtol=1e-14)
        # the general acceleration -G M(<r) x / r^3 with M(<r) = M r^2 / (r + a)^2
        want = -G * 800.0 / (r + 0.5) ** 2 / r
        np.testing.assert_allclose(bg.acceleration(pos, 0.2), want[:, None] * pos, rtol=1e-12)
        # the density integrates to the enclosed mass (r = 0 .. 2 pc)
        mass, _ = quad(lambda s: 4 * np.pi * s**2 * bg.profile.density(s, 800.0, 0.5), 0, 2)
        assert mass == pytest.approx(800.0 * 4.0 / 2.5**2, rel=1e-9)


#: the example modules docs/design.md shows, which the repository does not hold
EXAMPLE_MODULES = {
    "dcaf_extract/formats/arepo.py",
    "dcaf_sim/integrators/hermite.py",
    "dcaf_sim/gas/hernquist.py",
}
#: a repository path as the docs write one
REPO_PATH = re.compile(
    r"(?<![\w/.-])((?:tests|benchmarks|dcaf_extract|dcaf_sim|notebooks|scripts|docs)"
    r"/[\w/.-]*\w\.(?:py|md|toml|ipynb|ecsv|sh))"
)


def test_the_docs_name_files_that_exist():
    """Every file path the docs give (a test, a module, a benchmark) is in the repository."""
    root = DESIGN.parents[1]
    docs = [*sorted((root / "docs").glob("*.md")), root / "README.md", root / "CONTRIBUTING.md"]
    docs += [root / "notebooks" / "README.md", root / "tests" / "fixtures" / "README.md"]
    missing = [
        f"{doc.relative_to(root)}:{number}: {path}"
        for doc in docs
        for number, line in enumerate(doc.read_text().splitlines(), 1)
        for path in REPO_PATH.findall(line)
        if path not in EXAMPLE_MODULES and not (root / path).exists()
    ]
    assert not missing, "\n".join(missing)
    assert all(path in DESIGN.read_text() for path in EXAMPLE_MODULES)
