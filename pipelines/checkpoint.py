"""Reading a trained network's checkpoint without Lightning: a Lightning checkpoint of one of
the project's LightningModules (the injected network's tensors under ``net.``) or a plain
``{"state_dict", "hyper_parameters"}``; and the content hash every checkpoint carries.

The hash (`HASH_KEY`, `state_hash`): SHA-256 over the checkpoint's ``state_dict`` as saved,
every entry in sorted name order, each as its name, dtype and shape followed by the tensor's
bytes in C (row-major) order (so a channels_last tensor hashes as its logical values). Written
by the LightningModules (`models.lit_base.StepsModule.on_save_checkpoint`: train.py's
best.ckpt / last.ckpt) and by `pipelines.fold.FoldingController.save` (policy.pt); checked by
`read_checkpoint` (every predictor and export.py) and by train.py before it resumes. A
mismatch is a ValueError naming the file (a flipped byte in the weights, which a range check
does not see, would change every prediction).

A checkpoint without the hash (written before it was recorded, such as the committed
``reports/fold_control/policies/*/policy.pt``) still loads, with a logged warning (once per
file and process) that its weights cannot be checked; ``python -m pipelines.checkpoint stamp
SRC [DST]`` writes a copy with the hash of its current contents (stamp a file you trust: the
hash vouches for the bytes as they are, not as they were trained).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path

import torch

log = logging.getLogger("checkpoint")

#: the checkpoint dict's key holding `state_hash` of its ``state_dict``
HASH_KEY = "laundrylab_state_sha256"
_HASH_VERSION = b"laundrylab state_dict sha256 v1\n"
_warned: set[str] = set()


def state_hash(state: Mapping) -> str:
    """SHA-256 (hex) of a ``state_dict``: names, dtypes, shapes and bytes of every tensor, in
    sorted name order (a non-tensor entry: its name and ``repr``)."""
    h = hashlib.sha256(_HASH_VERSION)
    for name in sorted(state):
        v = state[name]
        if torch.is_tensor(v):
            t = v.detach().cpu().contiguous()
            h.update(json.dumps([name, str(t.dtype).removeprefix("torch."), list(t.shape)]).encode() + b"\n")
            h.update(t.reshape(-1).view(torch.uint8).numpy())
        else:
            h.update(json.dumps([name, "value", repr(v)]).encode() + b"\n")
    return h.hexdigest()


def stamp(ckpt: dict) -> dict:
    """``ckpt`` with `HASH_KEY` set to `state_hash` of its ``state_dict`` (in place; returned)."""
    ckpt[HASH_KEY] = state_hash(ckpt["state_dict"])
    return ckpt


def verify(ckpt: dict, path: str | Path, what: str = "") -> bool:
    """Check ``ckpt`` (loaded from ``path``) against its recorded hash: True when it matches,
    False (and a warning, once per file) when it has none; ValueError naming the file when it
    differs."""
    recorded = ckpt.get(HASH_KEY)
    kind = f"{what} checkpoint" if what else "checkpoint"
    if recorded is None:
        key = str(Path(path).resolve())
        if key not in _warned:
            _warned.add(key)
            log.warning("%s: no content hash in this %s (written before laundrylab recorded one): its weights cannot be "
                        "checked for corruption; `python -m pipelines.checkpoint stamp %s COPY` writes a copy with the hash "
                        "of its current contents", path, kind, path)  # fmt: skip
        return False
    actual = state_hash(ckpt["state_dict"])
    if recorded != actual:
        raise ValueError(f"{path}: {kind} fails its integrity check: the SHA-256 of its weights is {actual[:16]}..., "
                         f"the one recorded when it was saved {str(recorded)[:16]}...; the file is corrupt or was altered")  # fmt: skip
    return True


def read_checkpoint(path: str | Path, what: str) -> tuple[dict, dict, dict]:
    """(the checkpoint, the network's ``state_dict``, its hyper-parameters) of the ``what``
    (e.g. "FoldNet") checkpoint at ``path``, read with ``weights_only=True`` (a file cannot run
    code). FileNotFoundError if there is none; ValueError if it is not a torch file of plain
    tensors and values, holds no ``state_dict``, its weights differ from the content hash
    recorded when it was saved (`verify`; a file without one loads with a warning), or a weight
    is not finite (a corrupt file: NaN weights would decide every prediction alike)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such checkpoint")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:
        raise ValueError(f"{path}: not a readable {what} checkpoint (loaded with weights_only=True): {e}") from None
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), Mapping):
        raise ValueError(f"{path}: not a {what} checkpoint (no state_dict)")
    verify(ckpt, path, what)
    hp = ckpt.get("hyper_parameters") or ckpt.get("hparams") or {}
    state = ckpt["state_dict"]
    if any(k.startswith("net.") for k in state):  # a LightningModule's: the injected net
        state = {k.removeprefix("net."): v for k, v in state.items() if k.startswith("net.")}
    bad = [k for k, v in state.items() if torch.is_tensor(v) and v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        n = sum(int((~torch.isfinite(state[k])).sum()) for k in bad)
        raise ValueError(f"{path}: not a usable {what} checkpoint: {n} non-finite weights in {len(bad)} tensors "
                         f"(first {bad[0]!r}); the file is corrupt")  # fmt: skip
    return ckpt, state, hp


def kind(state: Mapping, hp: Mapping) -> str:
    """What network a checkpoint holds, from its ``state_dict`` (``net.`` prefix or not) and
    hyper-parameters: ``FoldNet``, ``HangNet <head>``, ``folding policy`` or ``unknown network``."""
    keys = {k.removeprefix("net.") for k in state}
    if "head.3.weight" in keys:  # FoldNet's dense head
        return "FoldNet"
    if hp.get("head") is not None:
        return f"HangNet {hp['head']}"
    if {"hidden.weight", "out.weight", "input_scale"} <= keys:
        return "folding policy"
    return "unknown network"


def stamp_file(src: str | Path, dst: str | Path | None = None) -> Path:
    """Write ``dst`` (default: ``src`` itself, replaced atomically) as ``src`` with the content
    hash of its current ``state_dict``; a file that has a hash must match it first."""
    src = Path(src)
    dst = Path(dst) if dst is not None else src
    ckpt = torch.load(src, map_location="cpu", weights_only=True)
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get("state_dict"), Mapping):
        raise ValueError(f"{src}: not a checkpoint (no state_dict)")
    if HASH_KEY in ckpt:
        verify(ckpt, src)
    tmp = dst.with_name(f".{dst.name}.tmp")
    torch.save(stamp(ckpt), tmp)
    os.replace(tmp, dst)
    return dst


def main(argv: list[str] | None = None) -> None:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m pipelines.checkpoint", description="checkpoint content hashes")
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("stamp", help="write a copy of SRC (or SRC itself) with the hash of its current weights")
    s.add_argument("src")
    s.add_argument("dst", nargs="?")
    v = sub.add_parser("verify", help="check a checkpoint against its hash")
    v.add_argument("path")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if a.cmd == "stamp":
        print(stamp_file(a.src, a.dst))
    else:
        ckpt = torch.load(a.path, map_location="cpu", weights_only=True)
        print(f"{a.path}: {'hash matches' if verify(ckpt, a.path) else 'no hash recorded'}")


if __name__ == "__main__":
    main()
