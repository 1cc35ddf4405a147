<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile of mock_raven_node (set by the node itself; see docs/driver.md, Memory).
     Readers allocate each sample's buffer when it arrives and free it when it is taken
     (DYNAMIC), instead of keeping a pool that grows to the largest sample ever received: a
     100,000-point goal is 8 MB serialised, and the default pool kept that for good. Data sharing
     stays off, as rmw_fastrtps sets it when it chooses the QoS itself. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_reader profile_name="mock_raven_reader" is_default_profile="true">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
      <historyMemoryPolicy>DYNAMIC</historyMemoryPolicy>
    </data_reader>
    <data_writer profile_name="mock_raven_writer" is_default_profile="true">
      <qos>
        <data_sharing>
          <kind>OFF</kind>
        </data_sharing>
      </qos>
      <historyMemoryPolicy>PREALLOCATED_WITH_REALLOC</historyMemoryPolicy>
    </data_writer>
  </profiles>
</dds>
