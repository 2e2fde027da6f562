"""PyTorch side of bench/train_vs_pytorch.sh: the same networks, data and update as
`wiresort bench train` (crates/policy/src/bench.rs), timed the same way. Prints one JSON object."""
import argparse, json, math, time

import torch
from torch import nn
import torch.nn.functional as F


class Mlp(nn.Module):
    def __init__(self, d_in, hidden=(256, 256, 256), d_out=7):
        super().__init__()
        dims = [d_in, *hidden, d_out]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))

    def forward(self, x):
        for i, l in enumerate(self.layers):
            x = l(x)
            x = torch.relu(x) if i < len(self.layers) - 1 else torch.tanh(x)
        return x


class ConvBlock(nn.Module):
    def __init__(self, cin, cout, k, groups):
        super().__init__()
        self.conv = nn.Conv1d(cin, cout, k, padding=k // 2)
        self.norm = nn.GroupNorm(groups, cout)

    def forward(self, x):
        return F.mish(self.norm(self.conv(x)))


class ResBlock(nn.Module):
    def __init__(self, cin, cout, cond, k, groups):
        super().__init__()
        self.b0, self.b1 = ConvBlock(cin, cout, k, groups), ConvBlock(cout, cout, k, groups)
        self.film = nn.Linear(cond, 2 * cout)
        self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else None
        self.cout = cout

    def forward(self, x, c):
        film = self.film(F.mish(c)).unsqueeze(-1)
        scale, bias = film[:, : self.cout], film[:, self.cout :]
        h = self.b1(self.b0(x) * scale + bias)
        return h + (x if self.skip is None else self.skip(x))


def sinusoidal(t, d):
    half = d // 2
    freqs = torch.exp(torch.arange(half, dtype=torch.float32) * (-math.log(10000.0) / max(half - 1, 1)))
    arg = t.float().unsqueeze(1) * freqs.unsqueeze(0)
    return torch.cat([arg.sin(), arg.cos()], 1)


class Unet1d(nn.Module):
    def __init__(self, action, cond, channels, k=5, groups=8, d=64, cond_mlp=()):
        super().__init__()
        self.d, self.levels = d, len(channels)
        self.t0, self.t1 = nn.Linear(d, 4 * d), nn.Linear(4 * d, d)
        dims = [cond, *cond_mlp]
        self.encoder = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        c = dims[-1] + d
        last = len(channels) - 1
        self.down = nn.ModuleList()
        for i, ch in enumerate(channels):
            cin = action if i == 0 else channels[i - 1]
            self.down.append(nn.ModuleList([
                ResBlock(cin, ch, c, k, groups), ResBlock(ch, ch, c, k, groups),
                nn.Conv1d(ch, ch, 3, stride=2, padding=1) if i < last else nn.Identity()]))
        self.mid = nn.ModuleList([ResBlock(channels[last], channels[last], c, k, groups) for _ in range(2)])
        self.up = nn.ModuleList()
        for i in reversed(range(last)):
            self.up.append(nn.ModuleList([
                ResBlock(2 * channels[i + 1], channels[i], c, k, groups), ResBlock(channels[i], channels[i], c, k, groups),
                nn.ConvTranspose1d(channels[i], channels[i], 4, stride=2, padding=1)]))
        self.head = nn.Sequential(ConvBlock(channels[0], channels[0], k, groups), nn.Conv1d(channels[0], action, 1))

    def forward(self, a, tau, cond):
        h = a.shape[1]
        m = 1 << (self.levels - 1)
        hp = -(-h // m) * m
        x = a.transpose(1, 2)
        if hp > h:
            x = F.pad(x, (0, hp - h))
        temb = self.t1(F.mish(self.t0(sinusoidal(tau * 1000.0, self.d))))
        for l in self.encoder:
            cond = F.mish(l(cond))
        c = torch.cat([temb, cond], 1)
        skips = []
        for r0, r1, down in self.down:
            x = r1(r0(x, c), c)
            skips.append(x)
            x = down(x)
        for r in self.mid:
            x = r(x, c)
        for r0, r1, up in self.up:
            x = up(r1(r0(torch.cat([x, skips.pop()], 1), c), c))
        return self.head(x)[:, :, :h].transpose(1, 2)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--net", choices=["mlp", "unet"], default="mlp")
    p.add_argument("--input-dim", type=int, default=60)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--channels", default="64,128,256")
    p.add_argument("--horizon", type=int, default=8)
    p.add_argument("--cond-mlp", default="")
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    pool = 8192
    x = torch.randn(pool, a.input_dim)
    if a.net == "mlp":
        net = Mlp(a.input_dim)
        y = torch.rand(pool, 7) * 2 - 1
        loss_fn = lambda idx: F.mse_loss(net(x[idx]), y[idx])
    else:
        net = Unet1d(7, a.input_dim, [int(c) for c in a.channels.split(",")],
                     cond_mlp=[int(c) for c in a.cond_mlp.split(",") if c])
        y = torch.rand(pool, a.horizon, 7) * 2 - 1

        def loss_fn(idx):
            a1 = y[idx]
            a0 = torch.randn_like(a1)
            tau = torch.rand(a.batch)
            t = tau.view(-1, 1, 1)
            return F.mse_loss(net((1 - t) * a0 + t * a1, tau, x[idx]), a1 - a0)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-3, weight_decay=1e-4)

    def run(n):
        for _ in range(n):
            idx = torch.randint(pool, (a.batch,))
            loss = loss_fn(idx)
            opt.zero_grad()
            loss.backward()
            opt.step()
            loss.item()

    run(a.warmup)
    t = time.perf_counter()
    run(a.steps)
    secs = time.perf_counter() - t
    print(json.dumps({
        "parameters": sum(q.numel() for q in net.parameters()),
        "steps_per_second": a.steps / secs,
        "ms_per_step": 1e3 * secs / a.steps,
        "torch": torch.__version__,
    }))


if __name__ == "__main__":
    main()
