# thor_tracker parameters (ros2 run panda_rl thor_tracker --ros-args --params-file thor_tracker.yaml)
thor_tracker:
  ros__parameters:
    # [x, y, w, h] of the object in the first image, px (top-left corner, size);
    # all zeros: none yet. Setting it at run time restarts the track.
    initial_box: [0.0, 0.0, 0.0, 0.0]
    base_tracker: siamfc        # siamfc (trained, weights/siamfc_small.pt) | ncc (training free)
    weights: ""                 # SiamFC weights; "" = thor_tracker_node/weights/siamfc_small.pt
    use_thor: true              # false: the base tracker alone
    lost_threshold: 0.7         # score below this: tracking false, no box, no position
                                # (SiamFC: on-target scores >= 0.74 on 99 % of held-out frames)
    plane_height: 0.03          # m, world z of the plane the box centre lies on (box half height)
    camera: scene               # MuJoCo camera of the push scene whose pose and fovy apply
    # THOR (thesis chapter 4)
    k_st: 3                     # short-term slots (0: no STM)
    k_lt: 5                     # long-term slots, base template included
    lower_bound: 0.5            # l of the lower bound (ensemble: 0.4 works better)
    lower_bound_type: dynamic   # static | dynamic (Eq. 4.3) | ensemble (Eq. 4.4)
    iou_threshold: 0.8          # ST-LT switch: below this IoU the LTM box wins, STM restarts
    tukey_alpha: 0.5            # Tukey mask taper before Gram computations
    masking: true
    modulation: true
    dilation: 10                # every 10th frame is a template candidate
