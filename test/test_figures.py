# Copyright 2026 The gear_vib_sim Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
``gear-vib figures``: the data behind each figure, not its pixels.

The command runs once, as a user runs it (a separate process).  Its CSV files are checked
against the paper's statements and the model's invariants: reduction curves monotone in
the crack size, impulses one pinion revolution (0.0300 s) apart, sidebands spaced by the
pinion frequency, the trends of Figs. 12 and 16.  The figures committed under docs/figures
and the figure block of docs/validation.md must be what the command writes.
"""
import os
from pathlib import Path
import shutil
import subprocess
import sys

from gear_vib_sim.apps.figures import DOC_BEGIN, DOC_END, FIGURES
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / 'docs'
FS = 51200.0
PINION_HZ = 2000.0 / 60.0
MESH_HZ = 30 * PINION_HZ
CONTACT_RATIO = 1.6326            # DATA.md, an independent computation


@pytest.fixture(scope='module')
def out(tmp_path_factory):
    """Run gear-vib figures into a fresh directory, with a copy of docs/validation.md."""
    top = tmp_path_factory.mktemp('figures')
    doc = top / 'validation.md'
    shutil.copy(DOCS / 'validation.md', doc)
    proc = subprocess.run(
        [sys.executable, '-m', 'gear_vib_sim.apps.cli', 'figures', '--out', str(top / 'figures'),
         '--update-doc', str(doc), '--quiet'], cwd=ROOT, capture_output=True, text=True,
        timeout=600, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr
    return top


def csv(out, name):
    """Return {column: values} of one CSV file the command wrote."""
    path = out / 'figures' / f'{name}.csv'
    header = path.read_text().splitlines()[0].split(',')
    data = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
    assert data.shape[1] == len(header)
    return {h: data[:, i] for i, h in enumerate(header)}


def captions(text):
    """Return {figure name: caption paragraph} of a page the command wrote."""
    found = {}
    for block in text.split('![')[1:]:
        name = block.split('](', 1)[1].split(')', 1)[0].rsplit('/', 1)[-1][:-4]
        found[name] = block.split('\n\n')[1]
    return found


def test_every_figure_has_its_png_data_and_caption(out):
    page = (out / 'figures' / 'index.md').read_text()
    caps = captions(page)
    assert list(caps) == list(FIGURES)
    for name in FIGURES:
        png = (out / 'figures' / f'{name}.png').read_bytes()
        assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 20000, name
        assert len(csv(out, name)) >= 2
        cap = caps[name]
        assert "paper's" in cap and 'Fig' in cap and 'Parameters' in cap, name
        assert '**Matches:**' in cap or '**Partly matches:**' in cap, name
    for name in ('crack_along_width', 'crack_in_depth', 'spectrum_along_width',
                 'spectrum_in_depth', 'mesh_stiffness_healthy', 'response_along_width'):
        assert '**Does not match' in caps[name], name
    for name in ('indicators_along_width', 'indicators_in_depth'):
        assert '**Not reproduced:**' in caps[name] and 'noise' in caps[name]


def test_healthy_mesh_stiffness_data(out):
    d = csv(out, 'mesh_stiffness_healthy')
    pairs = d['pairs_in_contact']
    assert set(np.unique(pairs)) == {1, 2}
    assert np.mean(pairs == 2) == pytest.approx(CONTACT_RATIO - 1, abs=0.01)
    k = d['mesh_stiffness_n_per_m']
    np.testing.assert_allclose(k, d['pair_entered_last_n_per_m']
                               + d['pair_entered_before_n_per_m'], rtol=1e-6)
    per = k.reshape(30, -1)                      # healthy: periodic in the mesh period
    np.testing.assert_allclose(per, np.tile(per[0], (30, 1)), rtol=1e-6)
    assert np.all(k[pairs == 2] > k[pairs == 1].max())
    assert np.all(d['mesh_stiffness_theta_f_rack_n_per_m'] > k)   # wider root base


@pytest.mark.parametrize('name', ['crack_along_width', 'crack_in_depth'])
def test_reduction_curves_grow_with_the_crack(name, out):
    d = csv(out, name)
    n = sum(c.startswith('reduction_') for c in d)
    red = np.array([d[f'reduction_{i}'] for i in range(n)])
    assert np.all(red[0] == 0)                               # the healthy pair first
    assert np.all(np.diff(red, axis=0) > 0)                  # monotone at every position
    assert np.all(np.argmax(red[1:], axis=1) == red.shape[1] - 1)   # largest at the tip
    k = np.array([d[f'pair_k_{i}_n_per_m'] for i in range(n)])
    np.testing.assert_allclose(1 - k / k[0], red, atol=1e-6)
    m = csv(out, f'{name}_mesh')
    mesh = np.array([m[f'mesh_k_{i}_n_per_m'] for i in range(n)])
    angle = m['mesh_angle_deg']
    engaged = (angle > 0.05) & (angle < d['pair_contact_angle_deg'][-1] - 0.05)
    assert np.all(np.diff(mesh[:, engaged], axis=0) < 0)
    np.testing.assert_allclose(mesh[:, (angle < -0.05) | (angle > 20.0)],
                               np.broadcast_to(mesh[0, (angle < -0.05) | (angle > 20.0)],
                                               (n, np.sum((angle < -0.05) | (angle > 20.0)))),
                               rtol=1e-9)


def test_impulses_are_one_pinion_revolution_apart(out):
    d = csv(out, 'residual')
    t = d['time_s']
    per_rev = int(round(FS / PINION_HZ))
    assert len(t) == 2 * per_rev
    assert np.diff(t) == pytest.approx(1 / FS, abs=2e-9)    # 8-digit CSV
    columns = [c for c in d if c.endswith('_residual_disp')]
    assert len(columns) == 8
    for c in columns:
        r = np.abs(d[c]).reshape(2, per_rev)
        peaks = t[np.argmax(r, axis=1) + [0, per_rev]]
        assert peaks[1] - peaks[0] == pytest.approx(0.0300, abs=1.5 / FS), c
    for name in ('response_along_width', 'response_in_depth'):
        r = csv(out, name)
        healthy = r['pinion_y_disp_0_m']
        for i in range(1, 5):
            res = np.abs(r[f'pinion_y_disp_{i}_m'] - healthy).reshape(2, per_rev)
            peaks = r['time_s'][np.argmax(res, axis=1) + [0, per_rev]]
            assert peaks[1] - peaks[0] == pytest.approx(0.0300, abs=1.5 / FS), (name, i)


@pytest.mark.parametrize('name', ['spectrum_along_width', 'spectrum_in_depth'])
def test_sidebands_are_spaced_by_the_pinion_frequency(name, out):
    d = csv(out, name)
    f = d['frequency_hz']
    assert f[1] - f[0] == pytest.approx(PINION_HZ / 4)        # 4 revolutions: 8.33 Hz bins
    cases = [d[c] for c in d if c.startswith('amplitude_')]
    healthy, largest = cases[0], cases[-1]
    h4 = np.argmin(np.abs(f - 4 * MESH_HZ))
    band = (f > 3500) & (f < 4500)
    # the crack's lines: every multiple of the pinion frequency around the 4th harmonic,
    # and nothing between them (the modulation is once per pinion revolution)
    lines = band & (largest > 1e-4 * largest[h4])
    offsets = (f[lines] - 4 * MESH_HZ) / PINION_HZ
    np.testing.assert_allclose(offsets, np.round(offsets), atol=1e-4)   # 8-digit CSV
    assert set(np.round(offsets).astype(int)) >= set(range(-6, 7))
    between = band & (np.abs((f - 4 * MESH_HZ) / PINION_HZ
                             - np.round((f - 4 * MESH_HZ) / PINION_HZ)) > 0.1)
    assert np.all(largest[between] < 1e-9 * largest[h4])
    # healthy: the mesh harmonic only
    assert np.all(healthy[band & (np.abs(f - 4 * MESH_HZ) > 1)] < 1e-6 * healthy[h4])
    # sidebands grow with the crack; the mesh harmonics hardly change
    for k in (-1, 1):
        i = np.argmin(np.abs(f - 4 * MESH_HZ - k * PINION_HZ))
        assert np.all(np.diff([c[i] for c in cases]) > 0)
    for h in (1, 2, 3, 4):
        i = np.argmin(np.abs(f - h * MESH_HZ))
        assert max(abs(c[i] / healthy[i] - 1) for c in cases) < 0.01


def test_indicator_trends_along_the_width(out):
    d = csv(out, 'indicators_along_width')
    x, rms = d['crack_mm'], d['norm_rms_residual_disp']
    assert x[0] == 0 and x[-1] == pytest.approx(21.2)
    assert rms[0] == 0 and rms[-1] == 1 and np.all(np.diff(rms) > 0)
    along = np.polyfit(x[1:6], rms[1:6], 1)[0]                # per mm, 4-20 mm
    through = (rms[-1] - rms[5]) / (x[-1] - x[5])
    assert through > 5 * along > 0                            # the jump through the width
    kurt = d['kurtosis_residual_disp'][1:]
    assert (kurt.max() - kurt.min()) / kurt.max() < 0.1       # nearly constant: NOT the paper
    for col in ('norm_kurtosis_raw', 'norm_kurtosis_residual_noise_20nm'):
        assert np.all(np.diff(d[col]) > 0), col               # the alternatives that grow
    noise_alone = d['kurtosis_residual_disp_noise_2nm'][0]
    assert noise_alone == pytest.approx(3.0, abs=0.2)         # Gaussian noise


def test_indicator_trends_in_depth(out):
    d = csv(out, 'indicators_in_depth')
    x, rms = d['crack_mm'], d['norm_rms_residual_disp']
    assert np.all(np.diff(rms) > 0) and rms[-1] == 1
    half = np.argmin(np.abs(x - x[-1] / 2))
    assert (x[half] / x[-1]) ** 2 < rms[half] < x[half] / x[-1]   # between quadratic, linear
    kurt = d['kurtosis_residual_disp'][1:]
    assert (kurt.max() - kurt.min()) / kurt.max() < 0.1
    assert np.all(np.diff(d['norm_kurtosis_raw']) > 0)


def test_the_docs_show_what_the_command_writes(out):
    """docs/figures and the figure block of docs/validation.md are the command's output."""
    new = (out / 'figures' / 'index.md').read_text()
    assert (DOCS / 'figures' / 'index.md').read_text() == new, (
        'regenerate: gear-vib figures --out docs/figures --update-doc docs/validation.md')
    for name in FIGURES:
        assert (DOCS / 'figures' / f'{name}.png').is_file(), name
        assert (DOCS / 'figures' / f'{name}.csv').is_file(), name
    doc = (out / 'validation.md').read_text()
    assert (DOCS / 'validation.md').read_text() == doc
    block = doc.split(DOC_BEGIN, 1)[1].split(DOC_END, 1)[0]
    assert captions(block) == captions(new)
    assert block.count('](figures/') == 2 * len(FIGURES) + 2   # PNGs, CSVs, 2 mesh CSVs
    readme = (ROOT / 'README.md').read_text()
    shown = [n for n in FIGURES if f'(docs/figures/{n}.png)' in readme]
    assert 2 <= len(shown) <= 3
