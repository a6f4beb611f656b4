"""3D MinkUNet on spconv: voxelisation, augmentation, training, inference, self-training.

Public API (import from the submodules; this package stays light so ``pc2d --help`` is instant):

- ``models3d.minkunet``: ``MinkUNet``, ``build_minkunet(ModelConfig, features, num_classes)``
- ``models3d.backend``: ``get_backend(name)``, ``apply_cpu_fixes()`` (spconv CPU defects, see its docstring)
- ``models3d.train``: ``train_3d(Train3DConfig, resume=False)`` (DDP under torchrun)
- ``models3d.predict``: ``predict_scan(model, points (N,4), cfg) -> (N,) internal ids``, ``predict_scans`` (scans
  batched per forward pass), ``predict_dataset``
- ``models3d.self_train``: ``self_train(cfg)`` (the peer baseline)
- ``models3d.checkpoint``: ``load_minkunet(path) -> (model, meta)``
- ``models3d.config``: ``Train3DConfig`` and presets ``configs/models3d/{tiny,demo,paper}.yaml``
"""
