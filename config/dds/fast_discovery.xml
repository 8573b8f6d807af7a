<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant profile of the nodes that tde_control starts itself (tde demo, the
  benchmarks, the tests): every participant announces itself every 0.25 s instead of Fast DDS's
  default 3 s. A participant that starts later learns of an earlier one only from the earlier
  one's next periodic announcement (measured: 2.98-3.09 s in 18 of 20 tries; with this profile
  0.11-0.57 s), so each node start waited up to 3 s for its peers. A participant that stops
  announcing (a node killed with SIGKILL) leaves its peers' graph after 2 s, not Fast DDS's
  default 20 s: on the events executor (the nodes' default) a publisher's ghost counts as a
  second source until then (docs/reliability.md, "One source per input").
  Everything else is Fast DDS's default. Set FASTRTPS_DEFAULT_PROFILES_FILE to your own file to
  replace it (docs/deployment.md).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="tde_control_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration>
            <sec>2</sec>
            <nanosec>0</nanosec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>250000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
