# Detector defaults for a new model (architecture) and inference settings. A checkpoint carries its own copy.
input_size_px: 192          # px, square network input; 448-px camera frames are resized to this (CPU cost)
widths: [16, 32, 48, 64, 96]   # channels of the 5 backbone stages
neck_channels: 48
conf_threshold: 0.25        # detections below are dropped
nms_iou: 0.5
pre_nms_topk: 100
max_detections: 10
num_threads: 2              # torch intra-op threads for inference
ensemble_iou: 0.5           # IoU grouping the ensemble members' boxes of one object
low_light_below: 0.25       # frames with mean brightness (0-1) below this are gamma-lifted before the network (0 = off)
low_light_target: 0.45      # ... to about this mean: a camera ISP's low-light tone curve, not learned
