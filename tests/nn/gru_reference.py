#!/usr/bin/python3
# Reference values for tests/nn/gru_test.cc (TorchReference): a PyTorch nn.GRUCell run step by
# step over T=3 steps of B=2 sequences (in 2, hidden 3), with sequence 1 reset before step 2
# (h_prev = keep * h), and the gradients of loss = sum(c * outputs). The inputs are the closed
# forms below, which the C++ test rebuilds; the printed numbers were pasted into the test.
# Run: /usr/bin/python3 tests/nn/gru_reference.py
import math
import torch

torch.set_default_dtype(torch.float64)
I, H, B, T = 2, 3, 2, 3

def fill(n, f):
    return torch.tensor([f(i) for i in range(n)])

cell = torch.nn.GRUCell(I, H)
with torch.no_grad():
    cell.weight_ih.copy_(fill(3 * H * I, lambda i: 0.5 * math.sin(1.0 + i)).view(3 * H, I))
    cell.weight_hh.copy_(fill(3 * H * H, lambda i: 0.5 * math.cos(0.5 + i)).view(3 * H, H))
    cell.bias_ih.copy_(fill(3 * H, lambda i: 0.2 * math.sin(2.0 + i)))
    cell.bias_hh.copy_(fill(3 * H, lambda i: 0.2 * math.cos(3.0 + i)))
x = fill(T * B * I, lambda i: math.sin(0.7 * i + 0.3)).view(T, B, I).requires_grad_()
h0 = fill(B * H, lambda i: 0.4 * math.cos(1.3 * i)).view(B, H).requires_grad_()
keep = torch.ones(T, B)
keep[2, 1] = 0.0
c = fill(T * B * H, lambda i: math.cos(0.9 * i + 0.1)).view(T, B, H)

h, outs = h0, []
for t in range(T):
    h = cell(x[t], keep[t].unsqueeze(1) * h)
    outs.append(h)
out = torch.stack(outs)
(c * out).sum().backward()

def dump(name, t):
    print(f"// {name}")
    print(", ".join(f"{v:.9g}" for v in t.detach().reshape(-1).tolist()))

dump("out (T*B x H)", out)
dump("d_x (T*B x I)", x.grad)
dump("d_h0 (B x H)", h0.grad)
dump("d_weight_ih", cell.weight_ih.grad)
dump("d_weight_hh", cell.weight_hh.grad)
dump("d_bias_ih", cell.bias_ih.grad)
dump("d_bias_hh", cell.bias_hh.grad)
