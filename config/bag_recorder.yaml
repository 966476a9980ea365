# bag_recorder defaults: the one source of the recorder's parameter defaults (`payload_walk record` overrides them).
bag_recorder:
  ros__parameters:
    bag_path: ""                 # rosbag2 directory to create; "" = bags/run_<local date_time> under the working dir
    topics: ""                   # topics to record, separated by spaces or commas; "" = every discovered topic
    exclude_topics: ""           # topics never to record (same format), e.g. "/rosout /parameter_events"
    compression: zstd            # MCAP chunk compression: zstd, lz4 or none
    chunk_size_bytes: 1048576    # a chunk is closed (compressed, CRC'd, written) when it reaches this size [bytes]
    flush_period_s: 1.0          # ... or at least this often: bounds what a killed recorder loses [s]
    write_period_s: 0.05         # received messages are written to the bag at this steady pace [s]
    discovery_period_s: 0.1      # how often new topics are looked for [s] (as ros2 bag record polls)
    queue_depth: 100             # subscription queue depth per topic (keep-last)
    max_duration_s: 0.0          # stop and finalise the bag after this long (steady clock) [s]; 0 = until stopped
