"""Issue 14: no file-supplied text can inject C into an export, and a non-finite command is an error in C too.

The loader refuses unsafe names (tests/model/test_parameters.py); these tests bypass it (a Vehicle
with a hostile name and a vehicle file with a hostile file name) to show that the export itself
places such text only in fully escaped string literals.
"""

import dataclasses
import shutil
import subprocess

import pytest
from auvdepth.codegen import embed, embed_vectors
from auvdepth.codegen.c_text import c_string_literal
from auvdepth.model import default_vehicle_path, load_vehicle
from auvdepth.scripts.studies.design import embed_vectors as recorder

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-trigraphs", "-O0")
HOSTILE = [
    "a *\\\n/ #define isfinite(x) 1\n/* b",                    # the line splice: `*\` newline `/`
    "x */ #define isfinite(x) 1 /*",
    "trigraph ??/\n#define isfinite(x) 1",                     # ??/ is a backslash with -trigraphs
    'quote " and \\" and \'',
    "tab\there\rcr\x01\x7f caf\u00e9 \U0001F600 0123 \\0 \\x41",
]

_PROBE = r'''
#include <stdio.h>
#include <math.h>
#include "auvdepth_controller.h"
int main(void) {
    auvdepth_config cfg; auvdepth_state st; double x[AUVDEPTH_NX] = {0}, x_m = 0, diag[AUVDEPTH_N_DIAG];
    int rc;
    fputs(AUVDEPTH_VEHICLE_NAME, stdout); fputc(0, stdout);
    fputs(AUVDEPTH_VEHICLE_FILE, stdout); fputc(0, stdout);
    auvdepth_config_default(&cfg);
    if (auvdepth_init(&st, &cfg, x, 0.0) != AUVDEPTH_OK) return 3;
    x[AUVDEPTH_IX_Z] = NAN;
    rc = auvdepth_step(&st, &cfg, 0.0, x, &x_m, diag);
    return rc == AUVDEPTH_E_NONFINITE ? 0 : 4;
}
'''


def _hostile_vehicle(tmp_path, name, file_name):
    src = tmp_path / file_name
    src.write_bytes(default_vehicle_path().read_bytes())
    return dataclasses.replace(load_vehicle(), name=name, source=src)


@pytest.mark.parametrize("name", HOSTILE)
def test_hostile_names_are_inert_string_literals(tmp_path, vehicle, name):
    """Compiled with -Werror -trigraphs, the strings read back byte for byte and a NaN depth is still refused."""
    cc = shutil.which("cc")
    assert cc
    file_name = "v*\\\n??=??\"" + name.replace("/", "_")[:20] + ".toml"          # no "/" in a file name
    v = _hostile_vehicle(tmp_path, name, file_name)
    out = tmp_path / "out"
    vectors = recorder.record_test_vectors(vehicle, "backstepping-ndo", t_final=1.0)
    embed.export_controller(v, out, "backstepping-ndo", test_vectors=vectors)
    (out / "probe.c").write_text(_PROBE)
    build = subprocess.run([cc, *CFLAGS, "-o", "probe", "probe.c", "auvdepth_controller.c", "-lm"], cwd=out,
                           capture_output=True, text=True)
    assert build.returncode == 0 and build.stderr == "", build.stderr
    run = subprocess.run([str(out / "probe")], capture_output=True)
    assert run.returncode == 0, run.returncode
    got_name, got_file, _ = run.stdout.split(b"\0")
    assert got_name == name.encode()
    assert got_file == file_name.encode()
    for header in ("auvdepth_controller.h", "auvdepth_controller.c"):
        text = (out / header).read_text()
        assert name not in text and "isfinite(x) 1\n" not in text
    # The test-vector file: comment lines stay comments, the numbers still parse.
    lines = (out / "auvdepth_test_vectors.txt").read_text().splitlines()
    header_lines = [line for line in lines if not line[:1].isdigit()]
    assert all(line.startswith("#") for line in header_lines), header_lines
    assert len(embed_vectors.read_test_vectors(out / "auvdepth_test_vectors.txt").t) == len(vectors.t)


def test_c_string_escapes_everything_but_a_safe_set():
    lit = c_string_literal('a"b\\c?d\ne\u00e9*/')
    assert lit == '"a\\042b\\134c\\077d\\012e\\303\\251\\052/"'


_HUGE_GAIN = r'''
#include <stdio.h>
#include "auvdepth_controller.h"
int main(void) {
    auvdepth_config cfg; auvdepth_state st; double x[AUVDEPTH_NX] = {0}, x_m = -7, diag[AUVDEPTH_N_DIAG];
    int rc;
    auvdepth_config_default(&cfg);
    cfg.k1 = 1e308;                                  /* finite and > 0: the config check accepts it */
    if (auvdepth_init(&st, &cfg, x, 0.0) != AUVDEPTH_OK) return 3;
    x[AUVDEPTH_IX_Z] = 1.0;
    rc = auvdepth_step(&st, &cfg, 0.0, x, &x_m, diag);
    printf("%d %.17g\n", rc, x_m);
    return 0;
}
'''


def test_embedded_controller_refuses_a_non_finite_command(tmp_path, vehicle):
    out = tmp_path / "out"
    embed.export_controller(vehicle, out, "backstepping-ndo")
    (out / "huge.c").write_text(_HUGE_GAIN)
    build = subprocess.run([shutil.which("cc"), *CFLAGS, "-o", "huge", "huge.c", "auvdepth_controller.c", "-lm"],
                           cwd=out, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    rc, x_m = subprocess.run([str(out / "huge")], capture_output=True, text=True).stdout.split()
    assert int(rc) == -4                                  # AUVDEPTH_E_NONFINITE
    assert float(x_m) == 0.0                              # the output held at the last position
