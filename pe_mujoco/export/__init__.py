"""A trained policy a robot can run: the actor exported as ONNX or TorchScript (``graph``)
and the numpy-only module that builds its observation and maps its output to moves
(``runtime``). Nothing is imported here, so ``runtime`` loads without torch."""
