"""The node's Fast DDS writer profile: chosen before rclpy.init(), never over the user's own."""

import xml.etree.ElementTree as ET

from hydro_rig_sim.interface import dds_profile
from hydro_rig_sim.interface.dds_profile import PROFILE_PATH, PROFILES_ENV, use_node_profile

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def test_the_default_rmw_gets_the_packaged_profile():
    for rmw in ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp'):
        env = {'RMW_IMPLEMENTATION': rmw} if rmw else {}
        note = use_node_profile(env)
        assert env[PROFILES_ENV] == str(PROFILE_PATH), rmw
        assert '50 ms' in note and str(PROFILE_PATH) in note


def test_a_profile_file_of_the_users_own_is_kept():
    env = {PROFILES_ENV: '/lab/own_profiles.xml'}
    note = use_node_profile(env)
    assert env == {PROFILES_ENV: '/lab/own_profiles.xml'}
    assert '/lab/own_profiles.xml' in note


def test_other_rmw_implementations_are_left_alone():
    env = {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}
    use_node_profile(env)
    assert PROFILES_ENV not in env


def test_a_missing_profile_file_is_not_pointed_at(monkeypatch, tmp_path):
    monkeypatch.setattr(dds_profile, 'PROFILE_PATH', tmp_path / 'absent.xml')
    env = {}
    note = dds_profile.use_node_profile(env)
    assert PROFILES_ENV not in env and 'absent.xml' in note


def test_the_profile_sets_a_heartbeat_well_inside_the_writer_history():
    """Repair must start long before a sample leaves the 1000-sample (1 s at 1 kHz) history."""
    from hydro_rig_sim.interface.topics import SAMPLE_HISTORY_DEPTH
    root = ET.parse(PROFILE_PATH).getroot()
    writers = root.findall(f'{NS}data_writer')
    assert [w.get('is_default_profile') for w in writers] == ['true']
    hb = writers[0].find(f'{NS}times/{NS}heartbeatPeriod')
    period_s = int(hb.find(f'{NS}sec').text) + int(hb.find(f'{NS}nanosec').text) * 1e-9
    assert dds_profile.heartbeat_period_s() == period_s      # what the start-up line reports
    history_s = SAMPLE_HISTORY_DEPTH / 1000.0
    assert 0 < period_s <= history_s / 10
    # Only timing: the ROS QoS of every topic stays the node's own.
    assert writers[0].find(f'{NS}qos') is None and writers[0].find(f'{NS}topic') is None


def test_the_profile_announces_participants_well_inside_the_lockstep_settle_window():
    """A rig started beside a running recorder must find it before sample 0 (doc/lockstep.md)."""
    from hydro_rig_sim.ros.lockstep import SETTLE_S
    root = ET.parse(PROFILE_PATH).getroot()
    participants = root.findall(f'{NS}participant')
    assert [p.get('is_default_profile') for p in participants] == ['true']
    config = participants[0].find(f'{NS}rtps/{NS}builtin/{NS}discovery_config')
    assert [c.tag for c in config] == [f'{NS}leaseAnnouncement']    # only the announcements
    period_s = dds_profile.announcement_period_s()
    assert 0 < period_s <= SETTLE_S / 4


def test_node_profile_selects_the_profile_only_inside_the_block():
    env = {}
    with dds_profile.node_profile(env) as note:
        assert env == {PROFILES_ENV: str(PROFILE_PATH)} and '100 ms' in note
    assert env == {}
    env = {PROFILES_ENV: '/lab/own_profiles.xml'}
    with dds_profile.node_profile(env):
        assert env == {PROFILES_ENV: '/lab/own_profiles.xml'}
    assert env == {PROFILES_ENV: '/lab/own_profiles.xml'}
