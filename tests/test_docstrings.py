"""The public API documents itself: its numpydoc docstrings are validated and its Examples run.

:data:`PUBLIC` names every public object once: the top level (``warp_vortex.__all__``) and the extension
interfaces of the subpackages.  A class brings its public methods and properties along (those it defines
itself).  Each docstring is checked with :func:`numpydoc.validate.validate` for the codes in
:data:`CHECKED` (:data:`EXAMPLES` also for EX01), less the exceptions of :data:`ALLOWED`, each with its
reason; and every Examples section of the listed objects runs as a doctest (in a temporary directory,
with small inputs: E = 2 ensembles and short runs on the CPU).
"""

from __future__ import annotations

import doctest
import functools
import importlib
import inspect

import pytest
from numpydoc.validate import validate

import warp_vortex as wv
from warp_vortex import analysis

TOP_LEVEL = [
    "warp_vortex.CycleRun", "warp_vortex.limit_cycle_run", "warp_vortex.EnsembleFailureWarning",
    "warp_vortex.Scene", "warp_vortex.SceneBatch", "warp_vortex.TwoBodyWarning", "warp_vortex.Status",
    "warp_vortex.Tableau",
    "warp_vortex.Trajectory", "warp_vortex.default_repulsion_strength", "warp_vortex.mobility_matrix",
    "warp_vortex.mobility_models", "warp_vortex.perturbed_clusters", "warp_vortex.regular_cluster",
    "warp_vortex.regular_frequency", "warp_vortex.simulate", "warp_vortex.velocities",
    "warp_vortex.Stability", "warp_vortex.mode_perturbation", "warp_vortex.stability",
    "warp_vortex.stability_many", "warp_vortex.angle", "warp_vortex.angular_velocity",
    "warp_vortex.characteristic_frequency", "warp_vortex.cycle_type", "warp_vortex.fit_harmonics",
    "warp_vortex.harmonic_ratios", "warp_vortex.limit_cycle", "warp_vortex.mean_frequency",
    "warp_vortex.passings", "warp_vortex.spectrum", "warp_vortex.open_results",
]
"""Every function and class of ``warp_vortex.__all__``."""

DATA = {"__version__", "DEFAULT_DT", "TABLEAUS"}
"""Names of ``warp_vortex.__all__`` that are data, not validated here: a constant carries no docstring of its
own (``DEFAULT_DT`` and ``TABLEAUS`` are described by the string after their assignment)."""

EXTENSIONS = [
    "warp_vortex.engine.stepper.Stepper", "warp_vortex.engine.stepper.EnsembleState",
    "warp_vortex.engine.stepper.host_threads", "warp_vortex.engine.stepper.host_slices",
    "warp_vortex.device.layouts.KernelLayout",
    "warp_vortex.device.layouts.choice.choose", "warp_vortex.device.layouts.choice.lanes_preferred",
    "warp_vortex.device.layouts.choice.cpu_packed_preferred",
    "warp_vortex.engine.tableaus.tableau",
    "warp_vortex.engine.memory.memory_estimate", "warp_vortex.engine.memory.MemoryEstimate",
    "warp_vortex.engine.memory.require_memory",
    "warp_vortex.model.mobility.MobilityModel",
    "warp_vortex.engine.continuation.frames_done", "warp_vortex.engine.continuation.resumable",
    "warp_vortex.engine.continuation.continued", "warp_vortex.engine.continuation.join",
    "warp_vortex.engine.continuation.kept_from", "warp_vortex.engine.continuation.compacted",
    "warp_vortex.engine.continuation.extended", "warp_vortex.engine.continuation.simulate_in_segments",
    "warp_vortex.experiments.sweeps.run_sweep", "warp_vortex.experiments.sweeps.parse_sweep",
    "warp_vortex.experiments.sweeps.load_sweep", "warp_vortex.experiments.sweeps.batches",
    "warp_vortex.engine.simulate.batch_launch_frames", "warp_vortex.model.batch.as_batch",
    "warp_vortex.io.results.open_results", "warp_vortex.io.results.Results",
    "warp_vortex.io.results.create_results", "warp_vortex.io.results.write_point",
    "warp_vortex.io.resumable.Cases", "warp_vortex.io.resumable.other_code",
    "warp_vortex.io.durable.written_beside", "warp_vortex.io.durable.written_h5", "warp_vortex.io.durable.exclusive",
    "warp_vortex.experiments.studies.run_study",
    "warp_vortex.experiments.figures.plot", "warp_vortex.experiments.figures.make_figure",
    "warp_vortex.experiments.figures.angles_figure", "warp_vortex.experiments.figures.gaps_figure",
    "warp_vortex.experiments.figures.spectrum_figure", "warp_vortex.experiments.figures.snapshots_figure",
    "warp_vortex.experiments.figures.clusters_figure", "warp_vortex.experiments.figures.drafting_figure",
    "warp_vortex.experiments.figures.animation", "warp_vortex.experiments.figures.save_animation",
    "warp_vortex.bench.harness.run_bench",
    "warp_vortex.analysis.HarmonicFit", "warp_vortex.analysis.LimitCycle",
    "warp_vortex.analysis.frames_in_window", "warp_vortex.analysis.radial_displacement",
    "warp_vortex.provenance.provenance", "warp_vortex.provenance.source_provenance",
    "warp_vortex.display.compact_repr",
]
"""The interfaces an extension or a script builds on (the rest of ``warp_vortex.analysis.__all__`` is at the
top level)."""

PUBLIC = TOP_LEVEL + EXTENSIONS
"""Every public object, once."""

EXAMPLES = set(TOP_LEVEL) | {
    "warp_vortex.engine.stepper.Stepper", "warp_vortex.experiments.sweeps.run_sweep",
    "warp_vortex.io.results.open_results", "warp_vortex.device.layouts.choice.choose",
    "warp_vortex.engine.memory.memory_estimate",
}
"""Objects that must show an Examples section (EX01); their methods need none."""

CHECKED = {
    # the docstring and its sections: present, opened and closed where numpydoc wants, in numpydoc's order,
    # known, no tabs or double blank lines, reST directives well formed
    "GL01", "GL02", "GL03", "GL05", "GL06", "GL07", "GL08", "GL09", "GL10",
    # a one-line summary sentence in the imperative, capitalised and ending with a period
    "SS01", "SS02", "SS03", "SS04", "SS05", "SS06",
    # every parameter documented, in order, with a type (numpydoc's spelling: int, bool, str) and a description
    # that is a sentence; none documented that the signature lacks
    "PR01", "PR02", "PR03", "PR04", "PR05", "PR06", "PR07", "PR08", "PR09", "PR10",
    # a Returns (or Yields) section for what returns a value, with a type line and a description (a sentence)
    "RT01", "RT02", "RT03", "RT04", "RT05", "YD01",
    # See Also entries, where there are any, with a description that is a sentence
    "SA02", "SA03", "SA04",
}
"""numpydoc's codes checked for every object of :data:`PUBLIC`.  Not checked, on purpose: ES01 (a short
function needs no extended summary), SA01 (a See Also section is optional) and EX01 outside :data:`EXAMPLES`
(an extension interface's methods are shown by the Examples of their class)."""

ALLOWED: dict[tuple[str, str], str] = {
    ("warp_vortex.Status", "PR01"): "an IntEnum: numpydoc reads the signature of Enum's functional API "
                                    "(value, names, module, qualname, type, start, boundary), not parameters",
}
"""(name, code) -> why that object may break that check."""


def resolve(name: str):
    """The object a dotted name points at: the longest importable module, then attributes."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for attr in parts[cut:]:
            obj = inspect.getattr_static(obj, attr) if inspect.isclass(obj) else getattr(obj, attr)
        return obj
    raise ImportError(name)


def members(name: str) -> list[str]:
    """The public methods and properties a class defines itself (none for a function)."""
    obj = resolve(name)
    if not inspect.isclass(obj):
        return []
    kinds = (property, functools.cached_property, classmethod, staticmethod)
    return [f"{name}.{key}" for key, value in vars(obj).items()
            if not key.startswith("_") and (inspect.isfunction(value) or isinstance(value, kinds))]


def validated_names() -> list[str]:
    """:data:`PUBLIC` with the members of its classes."""
    return [m for name in PUBLIC for m in [name, *members(name)]]


def needs_examples(name: str) -> bool:
    return name in EXAMPLES


def findings(name: str) -> list[str]:
    """numpydoc's findings for ``name`` among the checked codes, less the allowed ones."""
    codes = CHECKED | ({"EX01"} if needs_examples(name) else set())
    return [f"{code}: {message}" for code, message in validate(name)["errors"]
            if code in codes and (name, code) not in ALLOWED]


def test_the_list_covers_the_top_level_and_the_analysis_names():
    top = {name.removeprefix("warp_vortex.") for name in TOP_LEVEL}
    assert top | DATA == set(wv.__all__), "warp_vortex.__all__ and TOP_LEVEL (or DATA) differ"
    listed = {id(resolve(name)) for name in PUBLIC}
    assert [n for n in analysis.__all__ if id(getattr(analysis, n)) not in listed] == []
    assert len(PUBLIC) == len(set(PUBLIC))
    assert {name for name, _ in ALLOWED} <= set(validated_names()), "an exception for a name not validated"


@pytest.mark.parametrize("name", validated_names())
def test_numpydoc_sections(name):
    assert findings(name) == []


def test_the_check_fails_on_an_undocumented_parameter(monkeypatch):
    """Deleting a parameter's entry (here ``seed`` of perturbed_clusters) is a PR01 finding."""
    doc = wv.perturbed_clusters.__doc__
    entry = doc[doc.index("    seed : "):doc.index("\n\n", doc.index("    seed : "))] + "\n"
    monkeypatch.setattr(wv.perturbed_clusters, "__doc__", doc.replace(entry, ""))
    assert any(f.startswith("PR01") and "seed" in f for f in findings("warp_vortex.perturbed_clusters"))


def examples(name: str) -> list[doctest.DocTest]:
    """The doctests of the docstring of ``name`` (not those of its members, listed on their own)."""
    obj = resolve(name)
    obj = obj.fget if isinstance(obj, property) else obj
    finder = doctest.DocTestFinder(recurse=False)
    return [test for test in finder.find(obj, name, module=False, globs={}) if test.examples]


@pytest.mark.parametrize("name", [n for n in validated_names() if examples(n)])
def test_examples_run(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    report = []
    for test in examples(name):
        runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)
