"""The file-formats page is the output of its generator, and the loaders' schemas document every key (issue 26)."""

import dataclasses

from auvdepth.control import bounds, reference
from auvdepth.model.schema import PARAM_INFO, PARAM_NAMES
from auvdepth.scripts import docs_formats
from auvdepth.scripts.simulation import environment
from auvdepth.scripts.studies.robustness import plants, sweep_spec


def test_the_committed_page_is_the_generators_output():
    assert docs_formats.PAGE.read_text() == docs_formats.render(), \
        "docs/file-formats.md is stale: run python -m auvdepth.scripts.docs_formats --write"


def test_every_key_the_loaders_accept_has_its_unit_and_meaning():
    assert set(PARAM_INFO) == set(PARAM_NAMES)
    assert set(bounds.BOUND_INFO) == set(bounds.BOUND_NAMES)
    assert set(reference.SEGMENT_INFO) == {"t_start", "t_end", "kind", "heading", *(k for ks in reference.SEGMENT_KINDS.values() for k in ks)}
    assert set(sweep_spec.TOP_INFO) == set(sweep_spec._TOP)
    docs = docs_formats._field_docs(plants.MonteCarloSpec)
    assert {f.name for f in dataclasses.fields(plants.MonteCarloSpec)} <= set(docs)


def test_the_page_has_a_row_for_every_key():
    page = docs_formats.render()
    keys = [*PARAM_NAMES, *bounds.BOUND_NAMES, *reference.SEGMENT_INFO, *sweep_spec._TOP, *sweep_spec.PLANT_KEYS,
            *(k for sec in environment.SCHEMA.values() for k in sec)]
    missing = [k for k in keys if f"| `{k}` |" not in page]
    assert not missing, missing
    assert "| `x_m_rate_max` | number | m/s | 0.5 | > 0 |" in page          # default from the packaged file
    assert "| `K_pp` | number | kg m²/rad² | -0.13 | < 0 |" in page          # the loader's sign check
    assert "its `t_start` + 100 s" in page


def test_the_sweep_loader_uses_the_documented_defaults(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[grid]\nuncertainty = [0.0, 0.1]\n')
    spec = sweep_spec.load_sweep(f)
    assert (spec.dt, spec.seed, spec.plants_per_cell, spec.chunk_runs, spec.transient_s) == tuple(
        sweep_spec.TOP_DEFAULTS[k] for k in ("dt", "seed", "plants_per_cell", "chunk_runs", "transient_s"))
