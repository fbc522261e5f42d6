<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant defaults for the test bench's processes (pgbox-sim test sets
  FASTRTPS_DEFAULT_PROFILES_FILE to this file unless it is set already; docs/testing.md).

  Why: a participant that starts after another is often not found by its initial
  announcements, and is found only by its next periodic one, 3 s later by default: on this
  project's VM a node's service was seen by a running process after 0.3 s or after 3.0 s,
  about half the time each (python -m benchmarks.testbench.bench_lockstep, docs/measured.md).
  Every case of a suite starts gearbox_sim and the controller anew, so that wait was most of
  a short case's wall time. Announcing every 0.25 s bounds it; the lease (how long a silent
  participant is held alive) stays the default 20 s.

  The reliable writers' heartbeat every 0.1 s instead of 3 s: a reader that falls behind a
  burst (a lockstep call of 1000 states into the shared-memory port's queue of 512, a
  recorder starved of CPU) gets what it missed resent at the next heartbeat; with the default
  that was up to 3 s later (a recorder stopped 0.7 s after a run had half of its states).

  Nothing else is changed: transports, peers and the discovery range
  (ROS_AUTOMATIC_DISCOVERY_RANGE) stay rmw_fastrtps's.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="pgbox_bench" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="pgbox_bench_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
