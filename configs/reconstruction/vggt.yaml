# VGGT (facebook/VGGT-1B) as the frozen reconstruction backend.
# Weights: a hub id (cached by huggingface_hub; offline once cached) or a local .pt/.safetensors path.
# Fetch once with: hf download facebook/VGGT-1B model.safetensors
_target_: argus.reconstruction.VGGTReconstruction
weights: facebook/VGGT-1B
config: null              # null = the 1B architecture; or a config.json path / dict (tiny/config.json schema)
points_from: depth        # depth (unprojected with the predicted cameras; README: usually more accurate) | point_head
mode: crop                # crop (official default) | pad
image_width: 518          # multiple of 14; smaller trades accuracy for speed
conf_threshold: null      # e.g. 1.5 to drop low-confidence pixels (VGGT confidences are >= 1)
autocast: auto            # auto = bf16 on CUDA (fp16 below compute capability 8), fp32 on CPU; or false
frames_chunk_size: 8      # views per DPT chunk
compile: false            # torch.compile the aggregator
cache_dir: null
local_files_only: false
