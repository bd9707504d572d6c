# Configurations for `losim compare scenarios/quickstart.yaml --configs scenarios/configs/quickstart_loops.yaml`.
# Each name maps to a list of KEY=VALUE overrides, read exactly as `--set` values; the first
# configuration is the reference.  The gains are designed once, for the reference, and pinned
# in every configuration, except in one that overrides a key the design depends on
# (controller*, gyro*, motor*, gimbal*, control_hz, blocks*), which designs its own.
reference: []
faster-loop:            # gains designed anew (controller.*)
  - controller.closed_loop.natural_hz=30
lowpass:                # gains pinned: the reference's loop with a lowpass denoiser
  - denoiser.name=lowpass
prefilter:              # gains designed anew (blocks.*); a prefilter of the command is outside the
                        # feedback path, so the design gives the reference's gains again
  - "blocks={prefilter: {cutoff_hz: 5}}"
