<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS 2.9 profile for telementor VE stations (ve_station/src/dds/).
  UDPv4 on 127.0.0.1 only; builtin transports (and with them shared memory) off, so a
  small or read-only /dev/shm cannot crash a station and SIGKILL leaves no segments.
  Discovery is unicast to 127.0.0.1: initial peers on the loopback address, probing
  the ports of participant ids 0..maxInitialPeersRange-1 of the session's domain
  (so up to 16 stations/observers per domain on one host).
  For stations on several hosts: copy this file, replace 127.0.0.1 in the whitelist
  and initial peers with the hosts' addresses, and pass it to ve_station with its dds-profile option.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>telementor_udpv4_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>16</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="telementor_ve" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>telementor_udpv4_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <discovery_config>
            <!-- A vanished station is forgotten within ~3 s. -->
            <leaseDuration>
              <sec>3</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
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
  </profiles>
</dds>
