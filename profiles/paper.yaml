# The paper's scale (REACH: 50 subjects, 16 room cameras of which 2-4 are used, 2704x2028 @ 60 FPS,
# 175-degree chest fisheyes). Far beyond a CPU machine: meant for a workstation with GPUs.
synth:
  n_subjects: 50
  takes_per_subject: 4
  activities_per_take: 6
  duration_s: 120.0
  fps: 60.0
  n_room_cameras: 16
  room_width: 2704
  room_height: 2028
  chest_size: 1920
