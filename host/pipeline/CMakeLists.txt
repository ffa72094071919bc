# imulab::pipeline — the stages (source → correction → estimators → sinks), the Source and Sink
# interfaces, the simulated and file sources, the recorder and the stream hub, the benchmark scored
# on the stages (benchmark.hpp).
imulab_library(pipeline PUBLIC imulab::core imulab::io imulab::estimators imulab::sim imulab::analysis Threads::Threads
  PRIVATE imulab::hdf5 imulab::rosbag nlohmann_json::nlohmann_json)
