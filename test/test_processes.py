"""bringup's children's environment: Fast DDS on UDP alone unless the user chose (no ROS)."""

from omni_polar_control.cli.processes import DDS_TRANSPORTS, child_env


def test_fast_dds_gets_udp_alone_when_nothing_was_chosen():
    env = child_env({"PATH": "/bin", "ROS_DOMAIN_ID": "7"})
    assert env["FASTDDS_BUILTIN_TRANSPORTS"] == DDS_TRANSPORTS == "UDPv4"
    assert env["PATH"] == "/bin" and env["ROS_DOMAIN_ID"] == "7"  # the rest as given
    env = child_env({"RMW_IMPLEMENTATION": "rmw_fastrtps_dynamic_cpp"})
    assert env["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"


def test_a_users_choice_and_another_rmw_are_left_alone():
    assert child_env({"FASTDDS_BUILTIN_TRANSPORTS": "DEFAULT"})[
        "FASTDDS_BUILTIN_TRANSPORTS"] == "DEFAULT"
    assert "FASTDDS_BUILTIN_TRANSPORTS" not in child_env(
        {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})


def test_the_given_mapping_is_not_changed():
    given = {"A": "1"}
    child_env(given)
    assert given == {"A": "1"}
