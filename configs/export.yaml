# python export.py ckpt=PATH out=DIR
ckpt: ???
out: ???
opset: 17
formats: [onnx, pt2]

hydra:
  help:
    app_name: export
    template: |-
      python export.py: ship a trained HangNet checkpoint for a robot (ONNX, torch.export, model card).

        python export.py ckpt=runs/hangnet_classification/checkpoints/best.ckpt out=exports/hangnet_classification

      Options:
        ckpt=PATH                  a checkpoint written by train.py (read with weights_only=True)
        out=DIR                    the folder to write (model.onnx, model.pt2, model.json)
        opset=N                    the ONNX opset (default 17)
        formats=[onnx,pt2]         the HangNet weight files to write (model.onnx, model.pt2)

      Hydra: --cfg job (print the composed config), -m (multirun), --info, --hydra-help (all of Hydra's flags)
  output_subdir: null
  run:
    dir: .
defaults:
  - _self_
  - override hydra/job_logging: stdout
