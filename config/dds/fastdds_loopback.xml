<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Loopback-only Fast DDS profile (Fast DDS 2.14, ROS 2 Jazzy).
  Every process started by scripts/rsb and by the tests uses this file as its default
  participant profile (FASTRTPS_DEFAULT_PROFILES_FILE). Built-in transports are off; the only
  transports are shared memory and UDPv4 whitelisted to 127.0.0.1, and every locator
  (user data, discovery and initial peers) is on 127.0.0.1, so no DDS socket is bound on
  another address and no packet leaves the host.
  Do not combine with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: in Jazzy the rmw layer then
  adds its own un-whitelisted UDPv4 transport on top of this profile.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rsb_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>rsb_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <!-- Discovery is by unicast to the initial peer 127.0.0.1: announce to this many
             participant ports of the domain (the default of 4 is far too low for sim + lead +
             N barrels). Participant p of domain d listens on 7410 + 250 d + 2 p, so p < 120 keeps
             every announcement below the next domain's first port (7650 + 250 d). A larger range
             reaches domain d + 1's participants, which answer: two runs on adjacent domain ids
             then see each other's graph (tests/test_isolation.py). Up to 120 participants per
             domain discover one another this way; one beyond that is still found by the first
             120 from its own announcements. -->
        <maxInitialPeersRange>120</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="rsb_loopback_participant" is_default_profile="true">
      <rtps>
        <useBuiltinTransports>false</useBuiltinTransports>
        <userTransports>
          <transport_id>rsb_shm</transport_id>
          <transport_id>rsb_udp_loopback</transport_id>
        </userTransports>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>

    <!-- Every writer announces unacknowledged data every 100 ms (the default is 3 s): a reliable sample lost
         on a loaded host (a full shared-memory port) is repaired within 0.1 s, and a stopping node's last
         messages are acknowledged quickly (rsb_common.ros_adapter.flush_reliable). -->
    <data_writer profile_name="rsb_default_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
