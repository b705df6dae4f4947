; Folds (Neovim): each braced block.
[
  (assembly)
  (part)
  (partition)
  (step)
  (errors)
  (render)
  (camera_block)
  (rule)
] @fold
