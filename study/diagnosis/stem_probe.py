"""KYC diagnosis: how much of the trained KYC head's stem response comes from the ray channels.

    python results/diagnosis/kyc_fixed/stem_probe.py   (needs the retrained checkpoint outputs/kyc_diag/abs/checkpoints/last.pt)

Splits the first convolution of each camera encoder into its RGB and ray parts, on 32 training frames
(eval mode: centre crop), and prints their weight norms, spatial variance (within an image) and
variance across frames (what tells layouts apart)."""
import torch
from policies.evaluation import load_policy
from study.offline import _frames_dataset
p, _ = load_policy("outputs/kyc_diag/abs/checkpoints/last.pt")
ds = _frames_dataset(p, "data/bench_pick_place_fixed_cpu64")
items = [ds[int(i)] for i in range(0, len(ds), max(1, len(ds)//32))][:32]
batch = torch.utils.data.default_collate(items)
obs = {k: v for k, v in batch.items() if k != "action" and not k.endswith("_is_pad")}
with torch.no_grad():
    views = p.preprocess(obs)["views"][:, -1]  # [B, N, 9, h, w]
    encs = p.model.rgb_encoder if isinstance(p.model.rgb_encoder, torch.nn.ModuleList) else [p.model.rgb_encoder]
    for n, enc in enumerate(encs):
        conv = enc.backbone[0]
        x = views[:, n]
        W = conv.weight
        rgb = torch.nn.functional.conv2d(x[:, :3], W[:, :3], None, conv.stride, conv.padding)
        ray = torch.nn.functional.conv2d(x[:, 3:], W[:, 3:], None, conv.stride, conv.padding)
        # spatial variance per channel, averaged over channels and samples; and across-sample variance (what differs between layouts)
        sv = lambda t: t.var(dim=(-2, -1)).mean().item()
        xv = lambda t: t.var(dim=0).mean().item()
        print(f"camera {n}: |W_rgb| {W[:, :3].norm():.3f} |W_ray| {W[:, 3:].norm():.3f}; spatial var rgb {sv(rgb):.4f} ray {sv(ray):.4f}; "
              f"across-frame var rgb {xv(rgb):.5f} ray {xv(ray):.5f}")
