<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for a fleet spread over several hosts (docs/fleet.md).
    export FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/fastdds_fleet_peers.xml
  on every host, before starting gear-vib fleet or ros2 launch.
  * UDPv4 only: no shared-memory transport, so every sample goes over the network
    interface even when two participants share a machine (as in two network
    namespaces), and what is measured is what the network carries.
  * Initial peers: discovery is sent to these addresses (unicast) besides the default
    multicast, for networks that do not forward multicast.  Replace them by the
    addresses of your hosts; 10.231.0.1 and 10.231.0.2 are those of the two-namespace
    test (test/test_fleet_hosts.py).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>fleet_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="gear_vib_fleet" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>fleet_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <initialPeersList>
          <locator>
            <udpv4>
              <address>10.231.0.1</address>
            </udpv4>
          </locator>
          <locator>
            <udpv4>
              <address>10.231.0.2</address>
            </udpv4>
          </locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
