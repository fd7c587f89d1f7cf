# Demo scale: the whole `dvc repro` runs on a 2-core CPU machine. The paper's scale is
# profiles/paper.yaml (apply with `reach params apply` or `dvc exp run $(reach params set-args …)`).
base:
  seed: 0
synth:
  rooms: [living_a, living_b]
  n_subjects: 10
  takes_per_subject: 1
  activities_per_take: 1
  duration_s: 4.0
  fps: 15.0
  n_room_cameras: 4
  room_width: 640
  room_height: 480
  chest_size: 384
  chest_fov_deg: 175.0
  noise_sigma: 0.01
  max_start_offset_s: 0.5
  max_drift_ppm: 50.0
  drop_rate: 0.002
  strobe_lead_s: 0.8
synth_arctic:
  n_subjects: 2
  seqs_per_subject: 2
  n_frames: 24
  width: 320
  height: 240
