# Primary config of `ross export` (its own Hydra root): a trained radar checkpoint as ONNX or TorchScript.
#   ross export ckpt=RUN/checkpoints/last.ckpt [format=onnx|torchscript] [out=FILE] [size_px=128]
ckpt: ???             # a train.py checkpoint (its net_config, or its run folder's .hydra/config.yaml)
format: onnx          # onnx (the `export` extra: onnx, onnxruntime) | torchscript
out: null             # null = beside the checkpoint: <stem>.onnx / <stem>.torchscript.pt
size_px: 128          # the grid of the example input (the batch size stays dynamic)
opset: 17             # ONNX opset
check: true           # run the exported model on a batch of 3 and compare with the checkpoint (max |diff| <= tol)
tol: 1.0e-4
