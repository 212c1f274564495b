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

"""Consistency rules across parameters: the reason names what the user changed."""
from gear_vib_sim.physics import ParameterError, Simulator
from gear_vib_sim.physics.equations import CHANNELS
from gear_vib_sim.physics.params import ALL_SPECS
from gear_vib_sim.physics.validation import (check_buildable, check_channels,
                                             check_consistency)
import pytest

PARTIAL = {'crack_length_m': 0.01, 'crack_depth_m': 1e-3}


def _values(**changes):
    v = {k: s.default for k, s in ALL_SPECS.items()}
    v.update(changes)
    return v


def test_q2_above_q0_is_refused_on_a_partial_crack_too():
    """Eq. 20: the crack is deepest where it started, partial or through the width."""
    with pytest.raises(ParameterError, match='must not exceed q0') as err:
        check_consistency(_values(**PARTIAL, crack_depth_end_m=2e-3), {'crack_depth_end_m'})
    assert err.value.name == 'crack_depth_end_m'
    s = Simulator(PARTIAL)
    with pytest.raises(ParameterError) as err:
        s.prepare({'crack_depth_end_m': 2e-3})
    assert err.value.name == 'crack_depth_end_m'
    assert s.params['crack_depth_end_m'] == 0.0


def test_lowering_q0_below_q2_names_q0_and_q2():
    v = _values(crack_length_m=0.02, crack_depth_m=1e-3, crack_depth_end_m=1e-3)
    with pytest.raises(ParameterError) as err:
        check_consistency({**v, 'crack_depth_m': 5e-4}, {'crack_depth_m'})
    assert err.value.name == 'crack_depth_m' and 'crack_depth_end_m' in err.value.reason
    check_consistency({**v, 'crack_depth_m': 0.0, 'crack_depth_end_m': 0.0},
                      {'crack_depth_m', 'crack_depth_end_m'})


def test_a_face_narrower_than_the_crack_names_both():
    v = _values(**PARTIAL)
    with pytest.raises(ParameterError) as err:
        check_consistency({**v, 'face_width_m': 0.008}, {'face_width_m'})
    assert err.value.name == 'face_width_m' and 'crack_length_m' in err.value.reason
    with pytest.raises(ParameterError) as err:
        check_consistency({**v, 'crack_length_m': 0.03}, {'crack_length_m'})
    assert err.value.name == 'crack_length_m'


def test_a_low_sample_rate_is_blamed_on_the_sample_rate():
    """At start-up the changed set is what differs from the defaults: the sample rate."""
    with pytest.raises(ParameterError) as err:
        check_consistency(_values(sample_rate_hz=1000.0), {'sample_rate_hz'})
    assert err.value.name == 'sample_rate_hz' and 'Nyquist' in err.value.reason
    with pytest.raises(ParameterError) as err:
        check_consistency(_values(pinion_speed_rpm=15000.0), {'pinion_speed_rpm'})
    assert err.value.name == 'pinion_speed_rpm'


def test_a_profile_faster_than_the_sample_rate_allows_is_blamed_on_the_profile():
    with pytest.raises(ParameterError) as err:
        check_consistency(_values(speed_profile=[5.0, 15000.0]), {'speed_profile'})
    assert err.value.name == 'speed_profile'


@pytest.mark.parametrize('channel', ['time_s', 'pinion_angle'])
def test_the_always_published_channels_cannot_be_listed(channel):
    with pytest.raises(ParameterError, match='always') as err:
        check_channels(['pinion_y_accel', channel], CHANNELS)
    assert err.value.name == 'channels'


def test_an_unbuildable_change_is_refused_before_any_build():
    """A mass that would need 556 steps per sample: refused by the cost estimate."""
    with pytest.raises(ParameterError, match='steps per sample') as err:
        check_buildable(_values(gear_mass_kg=1e-4), {'gear_mass_kg'})
    assert err.value.name == 'gear_mass_kg'
    check_buildable(_values(load_torque_nm=10.0), {'load_torque_nm'})   # not a cost change


def test_an_empty_channel_list_is_refused():
    with pytest.raises(ParameterError, match='at least one') as err:
        check_channels([], CHANNELS)
    assert err.value.name == 'channels'
