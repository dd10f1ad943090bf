# @package _global_
# Every episode is served live to the Foxglove app through the SDK's WebSocket server
# (open ws://host:port in Foxglove), and recorded as usual (pushaff.logs.LiveView).
record: true
viz:
  name: live
  host: 127.0.0.1   # loopback only; 0.0.0.0 serves other machines
  port: 8765        # 0: a free port (printed)
