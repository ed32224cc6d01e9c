"""Inference-time fused copies of the BVU mapper and the place net (batch 1, eval mode, no autograd).

``FusedFrontEnd(mapper, place_net)`` runs ``PaperMapper`` and ``PaperPlaceNet`` (the "paper" and "small" designs)
on one frame as a handful of matrix products, computing what the modules compute (to float round-off):

* eval-mode BatchNorm is folded into the conv / transposed-conv weights (in float64, once, at construction);
* a 4x4 stride-2 conv (padding 1) is a 2x2 stride-1 conv over the space-to-depth (``pixel_unshuffle``) of the
  padded input: one strided copy into a preallocated zero-bordered buffer, one im2col copy, one GEMM;
* a 4x4 stride-2 transposed conv (padding 1) is four 2x2 convs (one per output phase), one batched GEMM; the
  phases are interleaved by the next layer's input copy; the last one (1 or 2 output channels) is one GEMM giving
  every tap at every input pixel, the four taps of each phase summed straight into the output map;
* activations are channels-last and live in buffers allocated once, so a call is a fixed list of kernels;
* the two encoders read the same frame: their first layers are one GEMM, the later ones one batched GEMM (when
  both encoders have the same layer shapes), and so are the first fully connected layers.

The copy is built from the modules' current weights: it does not follow later weight changes (``ESMNStream``
rebuilds it at ``reset()`` when ``FusedFrontEnd.version`` of the nets changed). The training modules are never
modified. Buffers are reused between calls, so one instance must not be called from two threads at once.
``FusedFrontEnd.supports(mapper, place_net)`` tells which nets the fused path covers (others run as modules).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .bvu_mapper import PaperMapper
from .pu import PaperPlaceNet


def _fold(weight: torch.Tensor, bias: torch.Tensor | None, bn: nn.Module | None, out_dim: int):
    """(weight, bias) of a conv (out_dim = 0) or transposed conv (out_dim = 1) with an eval-mode BatchNorm2d
    ``bn`` (or None) folded in, in float64. Returns (weight, bias (Cout,))."""
    w = weight.detach().double()
    cout = w.shape[out_dim]
    b = bias.detach().double() if bias is not None else w.new_zeros(cout)
    if bn is None:
        return w, b
    s = bn.weight.detach().double() / torch.sqrt(bn.running_var.detach().double() + bn.eps)
    shape = [1] * w.ndim
    shape[out_dim] = cout
    return w * s.reshape(shape), bn.bias.detach().double() + (b - bn.running_mean.detach().double()) * s


def _layers(seq: nn.Module) -> list[tuple[nn.Module, nn.Module | None, bool]] | None:
    """Flatten a Sequential of conv/deconv/linear [+ BatchNorm2d | Identity] [+ ReLU] blocks into
    (layer, bn or None, relu) triples; None if it holds anything else (or a BatchNorm in training mode)."""
    leaves = [m for m in seq.modules() if not isinstance(m, nn.Sequential)]
    out: list[tuple[nn.Module, nn.Module | None, bool]] = []
    for m in leaves:
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d, nn.Linear)):
            out.append((m, None, False))
        elif isinstance(m, nn.Flatten):
            continue
        elif isinstance(m, nn.Identity):
            if not out:
                return None
        elif isinstance(m, nn.BatchNorm2d):
            if not out or out[-1][1] is not None or out[-1][2] or m.training or not m.track_running_stats \
                    or not m.affine or isinstance(out[-1][0], nn.Linear):
                return None
            out[-1] = (out[-1][0], m, False)
        elif isinstance(m, nn.ReLU):
            if not out or out[-1][2]:
                return None
            out[-1] = (out[-1][0], out[-1][1], True)
        else:
            return None
    return out


def _is_k4s2p1(m: nn.Module) -> bool:
    return (m.kernel_size == (4, 4) and m.stride == (2, 2) and m.padding == (1, 1) and m.dilation == (1, 1)
            and m.groups == 1 and m.padding_mode == "zeros"
            and (not isinstance(m, nn.ConvTranspose2d) or m.output_padding == (0, 0)))


class _Down:
    """G groups of a 4x4 stride-2 conv (padding 1) + bias (+ ReLU) on channels-last input, one batched GEMM.

    weights: G tensors (Co, C, 4, 4) float64, biases: G tensors (Co,); size: the input's H = W. ``bind(x)`` fixes
    the input to a (G, H, H, C) view of a persistent buffer; ``__call__(x=None)`` (x: this call's input instead)
    returns ``out`` (G, O*O, Co), O = H/2, pixels row-major, channels last (overwritten by the next call)."""

    def __init__(self, weights: list[torch.Tensor], biases: list[torch.Tensor], size: int, relu: bool):
        G = len(weights)
        co, c = weights[0].shape[:2]
        o = size // 2
        q = o + 1
        self.G, self.C, self.Co, self.O, self.relu = G, c, co, o, relu
        # space-to-depth of the zero-padded input: u[g, A, B, e, f, c] = xpad[g, c, 2A + 1 - e, 2B + 1 - f]
        self.u = torch.zeros(G, q, q, 4 * c)
        # GEMM weight rows ordered (ti, tj, e, f, c): kernel row 2 ti + 1 - e, column 2 tj + 1 - f
        wk = [w.reshape(co, c, 2, 2, 2, 2).flip(3, 5).permute(2, 4, 3, 5, 1, 0).reshape(16 * c, co) for w in weights]
        self.w = torch.stack(wk).float().contiguous()
        self.b = torch.stack(biases).float().reshape(G, 1, co).contiguous()
        self.X = torch.empty(G, o * o, 16 * c)
        self.out = torch.empty(G, o * o, co)
        r = q * 4 * c  # u's row stride
        self._dst = self.u.as_strided((G, o, 2, o, 2, c), (q * r, r, r + 2 * c, 4 * c, 5 * c, 1))
        self._cols = self.u.as_strided((G, o, o, 2, 8 * c), (q * r, r, 4 * c, r, 1))
        self._Xv = self.X.view(G, o, o, 2, 8 * c)
        self._src: torch.Tensor | None = None
        self.in_relu = False  # apply the producer's ReLU while copying the input in (``_defer_relu``)

    def _source(self, x: torch.Tensor) -> torch.Tensor:
        sg, si, sj, sc = x.stride()
        o = self.O
        return x.as_strided((self.G, o, 2, o, 2, self.C), (sg, 2 * si, si, 2 * sj, sj, sc), x.storage_offset())

    def bind(self, x: torch.Tensor) -> None:
        self._src = self._source(x)

    def __call__(self, x: torch.Tensor | None = None) -> torch.Tensor:
        _load(self._dst, self._src if x is None else self._source(x), self.in_relu)
        self._Xv.copy_(self._cols)
        torch.baddbmm(self.b, self.X, self.w, out=self.out)
        if self.relu:
            self.out.relu_()
        return self.out


class _Up:
    """A 4x4 stride-2 transposed conv (padding 1) + bias (+ ReLU) on a channels-last (H, H, C) input: its four
    output phases (2x2 convs of the zero-padded input) as one batched GEMM.

    weight (C, Co, 4, 4) float64, bias (Co,). ``bind(x)``: x an (H, H, C) view of a persistent buffer, or the
    previous ``_Up``; ``__call__()`` returns ``out`` (4, H*H, Co): phase r*2 + s holds output pixels (2i+r, 2j+s)."""

    def __init__(self, weight: torch.Tensor, bias: torch.Tensor, size: int, relu: bool):
        c, co = weight.shape[:2]
        h, p = size, size + 2
        self.C, self.Co, self.H, self.relu = c, co, h, relu
        self.xp = torch.zeros(p, p, c)
        # phase (r, s), tap (a, b): padded input (i + r + a, j + s + b), kernel (3 - r - 2a, 3 - s - 2b)
        wf = weight.flip(2, 3).reshape(c, co, 2, 2, 2, 2)  # (c, co, a, r, b, s): flipped kernel index 2a + r
        self.w = wf.permute(3, 5, 2, 4, 0, 1).reshape(4, 4 * c, co).float().contiguous()
        self.b = bias.float().reshape(1, 1, co).expand(4, 1, co).contiguous()
        self.X = torch.empty(4, h * h, 4 * c)
        self.out = torch.empty(4, h * h, co)
        r = p * c  # xp's row stride
        self._cols = self.xp.as_strided((2, 2, h, h, 2, 2 * c), (r, c, r, c, r, 1))
        self._Xv = self.X.view(2, 2, h, h, 2, 2 * c)
        self._pairs: tuple[torch.Tensor, torch.Tensor] | None = None
        self.in_relu = False

    def bind(self, x) -> None:
        h, c = self.H, self.C
        r = (h + 2) * c
        if isinstance(x, _Up):  # the previous layer's phases, interleaved into this layer's padded input
            dst = self.xp.as_strided((h // 2, 2, h // 2, 2, c), (2 * r, r, 2 * c, c, 1), r + c)
            x = x.phase_view()
        else:
            dst = self.xp.as_strided((h, h, c), (r, c, 1), r + c)
        self._pairs = (dst, x)

    def __call__(self) -> torch.Tensor:
        _load(*self._pairs, self.in_relu)
        self._Xv.copy_(self._cols)
        torch.baddbmm(self.b, self.X, self.w, out=self.out)
        if self.relu:
            self.out.relu_()
        return self.out

    def phase_view(self) -> torch.Tensor:
        """``out`` (4, H*H, Co) as the (H, 2, H, 2, Co) view [i, r, j, s, co] of the (2H, 2H, Co) output."""
        h, co = self.H, self.Co
        n = h * h
        return self.out.as_strided((h, 2, h, 2, co), (h * co, 2 * n * co, co, n * co, 1))


class _UpTaps(_Up):
    """The last transposed conv (no ReLU, few output channels): one GEMM (P*P, C) @ (C, 16 Co) gives every tap of
    every output phase at every padded input pixel; the four taps of each phase are summed into the output map.
    ``__call__()`` returns a fresh (Co, 2H, 2H) map."""

    def __init__(self, weight: torch.Tensor, bias: torch.Tensor, size: int):
        c, co = weight.shape[:2]
        h, p = size, size + 2
        self.C, self.Co, self.H, self.relu = c, co, h, False
        self.xp = torch.zeros(p, p, c)
        wf = weight.flip(2, 3).reshape(c, co, 2, 2, 2, 2)  # (c, co, a, r, b, s)
        self.w = wf.permute(0, 3, 5, 2, 4, 1).reshape(c, 16 * co).float().contiguous()  # columns (r, s, a, b, co)
        # the bias rides on tap (0, 0) of every phase: each output pixel reads that tap exactly once
        self.b = torch.zeros(4, 4, co)
        self.b[:, 0] = bias.float()
        self.b = self.b.reshape(1, 16 * co)
        self.Y = torch.empty(p * p, 16 * co)
        k = 16 * co  # Y[(i + r + a) * p + (j + s + b), ((r * 2 + s) * 4 + a * 2 + b) * co + o]
        self._taps = [self.Y.as_strided((co, h, 2, h, 2), (1, p * k, p * k + 8 * co, k, k + 4 * co),
                                        a * p * k + b * k + (a * 2 + b) * co) for a in (0, 1) for b in (0, 1)]
        self._pairs = None
        self.in_relu = False

    def __call__(self) -> torch.Tensor:
        _load(*self._pairs, self.in_relu)
        h, co = self.H, self.Co
        n = 2 * h
        torch.addmm(self.b, self.xp.view(-1, self.C), self.w, out=self.Y)
        out = torch.empty(co, n, n)
        o5 = out.as_strided((co, h, 2, h, 2), (n * n, 2 * n, n, 2, 1))
        t = self._taps
        torch.add(t[0], t[1], out=o5)
        o5.add_(t[2])
        o5.add_(t[3])
        return out


def _load(dst: torch.Tensor, src: torch.Tensor, relu: bool) -> None:
    """dst <- src (a layer's input copy), through the producing layer's ReLU when it was deferred to here."""
    if relu:
        torch.clamp_min(src, 0.0, out=dst)
    else:
        dst.copy_(src)


def _defer_relu(producer, consumer) -> None:
    """Move ``producer``'s ReLU into ``consumer``'s input copy (it reads every output element once)."""
    if producer.relu:
        producer.relu, consumer.in_relu = False, True


def _chw_to_hwc(w: torch.Tensor, c: int, dim: int) -> torch.Tensor:
    """Reorder dimension ``dim`` (size c*4*4, index (c, h, w)) of a Linear weight / bias to (h, w, c)."""
    shape = list(w.shape)
    x = w.reshape(*shape[:dim], c, 4, 4, *shape[dim + 1:])
    x = x.movedim(dim, dim + 2)
    return x.reshape(shape)


def _linear(l: nn.Linear, c_in: int | None = None, c_out: int | None = None):
    """(weight^T (in, out), bias (1, out)) float32 of a Linear, its input (c_in) / output (c_out) features
    reordered from (c, 4, 4) to channels-last (4, 4, c) where given."""
    w, b = l.weight.detach().double(), l.bias.detach().double()
    if c_in is not None:
        w = _chw_to_hwc(w, c_in, 1)
    if c_out is not None:
        w, b = _chw_to_hwc(w, c_out, 0), _chw_to_hwc(b, c_out, 0)
    return w.t().float().contiguous(), b.float().reshape(1, -1).contiguous()


class FusedFrontEnd:
    """Fused inference copy of a ``PaperMapper`` and / or a ``PaperPlaceNet`` fed the same frame.

    ``__call__(frames (1,3,S,S)) -> (value (1,N,N), confidence (1,N,N) or None, embedding (1,D) or None)``; a net
    given as None (or not supported, see ``supports``) yields None in its place. Fresh output tensors per call.
    """

    def __init__(self, mapper: nn.Module | None, place_net: nn.Module | None):
        self.mapper = mapper if mapper is not None and self.supports_mapper(mapper) else None
        self.place_net = place_net if place_net is not None and self.supports_place_net(place_net) else None
        if self.mapper is None and self.place_net is None:
            raise ValueError("FusedFrontEnd: neither net is supported (PaperMapper / PaperPlaceNet, eval mode, "
                             "batch or no norm)")
        nets = [n for n in (self.mapper, self.place_net) if n is not None]
        sizes = {n.image_size for n in nets}
        if len(sizes) != 1:
            raise ValueError(f"FusedFrontEnd: the nets read frames of different sizes {sorted(sizes)}")
        self.image_size = s = sizes.pop()
        encs = [_layers(self.mapper.encoder)] if self.mapper is not None else []
        if self.place_net is not None:
            encs.append(_layers(self.place_net.features))
        folded = [[_fold(m.weight, m.bias, bn, 0) + (relu,) for m, bn, relu in e] for e in encs]
        self.shared = len(folded) == 2 and [w.shape for w, _, _ in folded[0]] == [w.shape for w, _, _ in folded[1]]
        if self.shared:  # first layer: one GEMM over both nets' filters; then one batched GEMM per layer
            (w0, b0, r0), (w1, b1, _) = folded[0][0], folded[1][0]
            chain = [_Down([torch.cat([w0, w1])], [torch.cat([b0, b1])], s, r0)]
            for i, ((wa, ba, ra), (wb, bb, _)) in enumerate(zip(folded[0][1:], folded[1][1:])):
                chain.append(_Down([wa, wb], [ba, bb], s >> (i + 1), ra))
            self.encoders = [chain]
        else:
            self.encoders = [[_Down([w], [b], s >> i, r) for i, (w, b, r) in enumerate(f)] for f in folded]
        for chain in self.encoders:
            for prev, layer in zip(chain, chain[1:]):
                o = prev.O
                if prev.G == layer.G:
                    layer.bind(prev.out.view(layer.G, o, o, layer.C))
                else:  # the shared first layer's filters, split into the two nets' channel groups
                    layer.bind(prev.out.view(o, o, layer.G, layer.C).permute(2, 0, 1, 3))
                _defer_relu(prev, layer)
        # encoder outputs as FC inputs: (G, 1, 16 Co) rows, pixels row-major, channels last
        self._feats = [chain[-1].out.view(chain[-1].G, 1, -1) for chain in self.encoders]
        self._heads()

    # -- which nets ----------------------------------------------------------------------------------------
    @staticmethod
    def _encoder_ok(seq: nn.Module, image_size: int) -> bool:
        layers = _layers(seq)
        if not layers or any(not isinstance(m, nn.Conv2d) or not _is_k4s2p1(m) or not r for m, _, r in layers):
            return False
        return image_size >> len(layers) == 4 and image_size == 4 << len(layers)

    @classmethod
    def supports_mapper(cls, m: nn.Module) -> bool:
        """A PaperMapper (batch or no norm, eval mode) on CPU float32."""
        if type(m) is not PaperMapper or not cls._on_cpu(m) or not cls._encoder_ok(m.encoder, m.image_size):
            return False
        head, dec = _layers(m.to_plan), _layers(m.decoder)
        if not head or len(head) != 2 or not all(isinstance(l, nn.Linear) and r and bn is None
                                                 for l, bn, r in head):
            return False
        if not dec or any(not isinstance(l, nn.ConvTranspose2d) or not _is_k4s2p1(l) for l, _, _ in dec):
            return False
        return not dec[-1][2] and dec[-1][1] is None and all(r for _, _, r in dec[:-1])

    @classmethod
    def supports_place_net(cls, m: nn.Module) -> bool:
        """A PaperPlaceNet (batch or no norm, eval mode) on CPU float32."""
        if type(m) is not PaperPlaceNet or not cls._on_cpu(m) or not cls._encoder_ok(m.features, m.image_size):
            return False
        head = _layers(m.head)
        return bool(head) and len(head) == 2 and all(isinstance(l, nn.Linear) and bn is None for l, bn, _ in head) \
            and head[0][2]

    @classmethod
    def supports(cls, mapper: nn.Module | None, place_net: nn.Module | None) -> bool:
        """Whether at least one of the nets runs fused."""
        return (mapper is not None and cls.supports_mapper(mapper)) or \
            (place_net is not None and cls.supports_place_net(place_net))

    @staticmethod
    def _on_cpu(m: nn.Module) -> bool:
        ts = list(m.parameters()) + list(m.buffers())
        return all(t.device.type == "cpu" and (not t.is_floating_point() or t.dtype == torch.float32) for t in ts)

    @staticmethod
    def version(*nets: nn.Module | None) -> tuple:
        """A signature of the nets' weights (tensor identities and in-place versions, training flags): it changes
        when weights are loaded, optimised or replaced, or a net is put in training mode."""
        sig = []
        for n in nets:
            if n is None:
                continue
            sig.append(tuple(m.training for m in n.modules()))
            sig.extend((id(t), t._version) for t in (*n.parameters(), *n.buffers()))
        return tuple(sig)

    # -- heads ---------------------------------------------------------------------------------------------
    def _heads(self) -> None:
        c_map, c_pu = self.encoders[0][-1].Co, self.encoders[-1][-1].Co
        self.map_fc = self.pu_fc = None
        if self.mapper is not None:
            (l0, _, r0), (l1, _, _) = _layers(self.mapper.to_plan)
            self.map_fc = [_linear(l0, c_in=c_map), _linear(l1, c_out=c_map)]
        if self.place_net is not None:
            (l0, _, _), (l1, _, r1) = _layers(self.place_net.head)
            self.pu_fc = [_linear(l0, c_in=c_pu), _linear(l1)]
            self.pu_relu = r1
        self.fc_shared = self.shared and self.map_fc[0][0].shape == self.pu_fc[0][0].shape
        if self.fc_shared:  # both first FC layers as one batched GEMM
            self.fc0_w = torch.stack([self.map_fc[0][0], self.pu_fc[0][0]])
            self.fc0_b = torch.stack([self.map_fc[0][1], self.pu_fc[0][1]])
            self.fc0_out = torch.empty(2, 1, self.fc0_w.shape[-1])
            self._hm, self._hp = self.fc0_out[0], self.fc0_out[1]
        else:
            if self.mapper is not None:
                self._hm = torch.empty(1, self.map_fc[0][0].shape[1])
            if self.place_net is not None:
                self._hp = torch.empty(1, self.pu_fc[0][0].shape[1])
        if self.mapper is not None:
            self._z = torch.empty(1, self.map_fc[1][0].shape[1])
            layers = _layers(self.mapper.decoder)
            self.decoder = []
            for i, (l, bn, r) in enumerate(layers):
                w, b = _fold(l.weight, l.bias, bn, 1)
                size = 4 << i
                self.decoder.append(_UpTaps(w, b, size) if i == len(layers) - 1 else _Up(w, b, size, r))
            first = self.decoder[0]
            first.bind(self._z.view(first.H, first.H, first.C))
            first.in_relu = True  # the last FC layer's ReLU, applied while loading the decoder
            for prev, layer in zip(self.decoder, self.decoder[1:]):
                layer.bind(prev)
                _defer_relu(prev, layer)

    # -- forward -------------------------------------------------------------------------------------------
    def __call__(self, frames: torch.Tensor):
        s = self.image_size
        if frames.shape != (1, 3, s, s) or frames.dtype != torch.float32 or frames.device.type != "cpu":
            raise ValueError(f"FusedFrontEnd: frames must be float32 (1, 3, {s}, {s}) on the CPU; got "
                             f"{frames.dtype} {tuple(frames.shape)}")
        x = frames.permute(0, 2, 3, 1)
        for chain in self.encoders:
            chain[0](x)
            for layer in chain[1:]:
                layer()
        if self.fc_shared:
            torch.baddbmm(self.fc0_b, self._feats[0], self.fc0_w, out=self.fc0_out).relu_()
        else:
            if self.mapper is not None:
                w, b = self.map_fc[0]
                torch.addmm(b, self._feats[0][0], w, out=self._hm).relu_()
            if self.place_net is not None:
                w, b = self.pu_fc[0]
                torch.addmm(b, self._feats[-1][-1], w, out=self._hp).relu_()
        value = conf = emb = None
        if self.mapper is not None:
            w, b = self.map_fc[1]
            torch.addmm(b, self._hm, w, out=self._z)  # its ReLU: in decoder[0]'s input copy
            for layer in self.decoder[:-1]:
                layer()
            out = self.decoder[-1]()
            value = out[0:1]
            conf = out[1:2] if self.mapper.confidence else None
        if self.place_net is not None:
            w, b = self.pu_fc[1]
            emb = torch.addmm(b, self._hp, w)
            if self.pu_relu:
                emb = emb.relu_()
            pn = self.place_net
            if pn.norm_scale is not None:
                emb = F.normalize(emb, dim=-1) * (pn.norm_scale * pn.dim ** 0.5)
        return value, conf, emb


__all__ = ["FusedFrontEnd"]
