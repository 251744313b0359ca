# Parameters of bag_replay (./run.sh bag_replay --ros-args --params-file bags/config/bag_replay.yaml -p bag:=DIR).
bag_replay:
  ros__parameters:
    bag: ""                    # bag directory (required)
    rate: 1.0                  # 1 = recorded timing, 2 = twice as fast
    topics: ["*"]              # topics to replay; ["*"] = all
    clock: false               # publish /clock from the bag's receive times
    clock_rate: 100.0          # Hz of bag time
    wait_for_subscribers: 0.0  # s to wait for a subscriber on every topic before starting
