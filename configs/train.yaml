# Detector training (python -m groundstation train / ensemble / make-model). Units in comments.
epochs: 30                 # full passes over the training split
batch_size: 16
lr: 0.003                  # AdamW peak learning rate, from scratch
finetune_lr: 0.001         # peak learning rate with --init (fine-tuning a base checkpoint)
weight_decay: 0.0005
warmup_epochs: 1.0         # linear warm-up, then cosine decay to 5 % of the peak
num_threads: 1             # torch threads; fixed (the count changes float sums); 1 also avoids OpenMP spin-waits on shared cores
eval_conf_threshold: 0.001 # detections kept for mAP (as YOLO val)
pr_conf_threshold: 0.25    # detections counted for precision / recall
eval_every_epochs: 1       # validate every k epochs (and always after the last)
