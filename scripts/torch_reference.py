#!/usr/bin/env python3
"""PyTorch reference of the adacred-model AdaCred transformer, for step-time comparison only.

Same architecture and shapes as model/benches/train_step.rs: batch 64, K = 10, 10 patches of 8
values + action + reward = 12 spatial tokens, D = 64 (4 heads, MLP ratio 4, GELU), 2 spatial +
2 temporal layers, pooling FC over the concatenated group, DynamicViT policy softmax, Gumbel-
sigmoid straight-through crediting, L_action (MSE) + alpha * L_eff, AdamW (two groups, wd 0.1,
betas 0.9/0.95), global-norm clip 1.0. Written from the paper, not from the Rust code's
numerics: it is a timing peer, not a numerical oracle.

Usage: /work/venvs/torch/bin/python scripts/torch_reference.py [--threads 2] [--iters 30]
"""
import argparse
import math
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

B, K, NP, PD, A, D, H, L = 64, 10, 10, 8, 1, 64, 4, 2


def policy_softmax(s, bias, policy):
    if bias is not None:
        s = s + bias
    if policy is None:
        return torch.softmax(s, -1)
    n = s.shape[-1]
    eye = torch.eye(n)
    keep = policy.reshape(policy.shape[0], 1, 1, n)
    w = keep + (1 - keep) * eye
    carries = (w > 0).expand_as(s)
    mx = torch.where(carries, s.detach(), torch.full_like(s, -1e30)).amax(-1, keepdim=True)
    e = torch.exp(torch.clamp(s - mx, max=80.0))
    num = e * w
    return num / (num.sum(-1, keepdim=True) + 1e-20)


class Attn(nn.Module):
    def __init__(self, d, h):
        super().__init__()
        self.qkv, self.proj, self.h = nn.Linear(d, 3 * d), nn.Linear(d, d), h

    def forward(self, x, bias=None, policy=None):
        b, n, d = x.shape
        q, k, v = self.qkv(x).reshape(b, n, 3, self.h, d // self.h).permute(2, 0, 3, 1, 4)
        att = policy_softmax(q @ k.transpose(-1, -2) / math.sqrt(d // self.h), bias, policy)
        return self.proj((att @ v).transpose(1, 2).reshape(b, n, d))


class Block(nn.Module):
    def __init__(self, d, h):
        super().__init__()
        self.ln1, self.attn, self.ln2 = nn.LayerNorm(d), Attn(d, h), nn.LayerNorm(d)
        self.mlp = nn.Sequential(nn.Linear(d, 4 * d), nn.GELU(), nn.Linear(4 * d, d))

    def forward(self, x, bias=None, policy=None):
        x = x + self.attn(self.ln1(x), bias, policy)
        return x + self.mlp(self.ln2(x))


def credit_fn(d):
    return nn.Sequential(nn.LayerNorm(d), nn.Linear(d, d // 2), nn.GELU(), nn.Linear(d // 2, 1))


def gumbel_st(logits, tau=1.0):
    u = torch.rand_like(logits).clamp(1e-6, 1 - 1e-6)
    soft = torch.sigmoid((logits + torch.log(u) - torch.log1p(-u)) / tau)
    return (soft > 0.5).float() - soft.detach() + soft


class AdaCred(nn.Module):
    def __init__(self):
        super().__init__()
        self.patch = nn.Linear(PD, D)
        self.patch_pos = nn.Parameter(torch.randn(NP, D) * 0.02)
        self.act, self.rew = nn.Linear(A, D), nn.Linear(1, D)
        self.state, self.rtg = nn.Linear(NP * PD, D), nn.Linear(1, D)
        self.t_pos = nn.Parameter(torch.randn(K, D) * 0.02)
        self.spatial = nn.ModuleList(Block(D, H) for _ in range(L))
        self.temporal = nn.ModuleList(Block(D, H) for _ in range(L))
        self.pool = nn.ModuleList(nn.Linear((NP + 2) * D, D) for _ in range(L))
        self.s_pred = nn.ModuleList(credit_fn(D) for _ in range(L))
        self.t_pred = nn.ModuleList(credit_fn(D) for _ in range(L))
        self.ln_f, self.head = nn.LayerNorm(D), nn.Linear(D, A)
        causal = torch.full((2 * K, 2 * K), -1e9).triu(1)
        self.register_buffer("causal", causal)

    def forward(self, obs, prev_a, rew, rtg, mode):
        """mode: 'off' | 'gumbel' | 'drop' (top-k at keep 50%, spatial only)."""
        b, k = obs.shape[:2]
        bk = b * k
        patches = self.patch(obs.reshape(bk, NP, PD)) + self.patch_pos
        fixed = torch.cat([self.act(prev_a.reshape(bk, 1, A)), self.rew(rew.reshape(bk, 1, 1))], 1)
        h = self.state(obs.reshape(b, k, NP * PD)) + self.t_pos[:k] + self.rtg(rtg)
        policy, keeps, s_patch, idx = None, [], patches, None
        for l in range(L):
            key_policy = None
            if mode == "gumbel":
                m = gumbel_st(self.s_pred[l](s_patch).squeeze(-1))
                policy = m if policy is None else policy * m
                keeps.append(policy)
                key_policy = torch.cat([torch.ones(bk, 2), policy], 1)
            elif mode == "drop" and l == 0:
                prob = torch.sigmoid(self.s_pred[l](s_patch).squeeze(-1))
                idx = prob.topk(math.ceil(0.5 * NP), dim=1).indices.sort(1).values
                s_patch = s_patch.gather(1, idx.unsqueeze(-1).expand(-1, -1, D))
            s = self.spatial[l](torch.cat([fixed, s_patch], 1), None, key_policy)
            fixed, s_patch = s[:, :2], s[:, 2:]
            if mode == "drop":
                full = torch.zeros(bk, NP, D).scatter(1, idx.unsqueeze(-1).expand(-1, -1, D), s_patch)
            elif policy is not None:
                full = s_patch * policy.unsqueeze(-1)
            else:
                full = s_patch
            g = self.pool[l](torch.cat([fixed, full], 1).reshape(b, k, -1)) + self.t_pos[:k]
            y = torch.stack([g, h], 2).reshape(b, 2 * k, D)
            kp = None
            if mode == "gumbel":
                m = gumbel_st(self.t_pred[l](g).squeeze(-1))
                keeps.append(m)
                kp = torch.stack([m, torch.ones_like(m)], 2).reshape(b, 2 * k)
            y = self.temporal[l](y, self.causal, kp)
            h = y.reshape(b, k, 2, D)[:, :, 1]
        return self.head(self.ln_f(h)), keeps


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=30)
    ap.add_argument("--cpu-time", action="store_true", help="report process CPU time, not wall")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = AdaCred()
    decay = [p for n, p in model.named_parameters() if p.dim() >= 2 and "pos" not in n]
    rest = [p for n, p in model.named_parameters() if not (p.dim() >= 2 and "pos" not in n)]
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": 0.1},
                             {"params": rest, "weight_decay": 0.0}], lr=1e-4, betas=(0.9, 0.95))
    obs = torch.randn(B, K, NP, PD)
    prev_a, rew, rtg, tgt = torch.randn(B, K, A), torch.randn(B, K, 1), torch.randn(B, K, 1), torch.randn(B, K, A)

    def step(mode):
        pred, keeps = model(obs, prev_a, rew, rtg, mode)
        loss = F.mse_loss(pred, tgt)
        if keeps:
            loss = loss + 2.0 * torch.stack([((k.mean(1) - 0.75) ** 2).mean() for k in keeps]).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()

    clock = time.process_time if args.cpu_time else time.perf_counter

    def timeit(fn, n):
        fn()
        if args.cpu_time:  # mean CPU time (process_time has coarse resolution per call)
            t = clock()
            for _ in range(n):
                fn()
            return 1e3 * (clock() - t) / n
        ts = []
        for _ in range(n):
            t = clock()
            fn()
            ts.append(clock() - t)
        ts.sort()
        return 1e3 * ts[len(ts) // 2]

    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, "
          f"{'cpu time (mean)' if args.cpu_time else 'wall (median)'}")
    print(f"train_step_stage1 {timeit(lambda: step('off'), args.iters):.2f} ms")
    print(f"train_step_stage2 {timeit(lambda: step('gumbel'), args.iters):.2f} ms")
    with torch.no_grad():
        t100 = timeit(lambda: model(obs, prev_a, rew, rtg, "off"), args.iters)
        t50 = timeit(lambda: model(obs, prev_a, rew, rtg, "drop"), args.iters)
    print(f"inference_keep100 {t100:.2f} ms")
    print(f"inference_keep50_drop {t50:.2f} ms  (speed-up {t100 / t50:.2f}x)")


if __name__ == "__main__":
    main()
