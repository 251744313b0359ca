"""vae_encoder: a thin rclpy shell over ``encoder.LatentEncoder``.

Subscribes to the camera image, publishes the latent mean and log-variance on
LATENT_STATE with the image's header, one latent per image. A wrong size or
encoding is converted when possible (``image_conversion``); anything else is
rejected with a logged reason, and the node keeps running.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from panda_common.parameters import ParameterError, schema_for

SCHEMA = schema_for("vae_encoder")
USAGE = SCHEMA.usage("""usage: vae_encoder [--help] [--ros-args --params-file vae_encoder_node/config/vae_encoder.yaml]

Encode every image on /camera/image_raw (sensor_msgs/Image) with the beta-VAE
encoder and publish msg_defs/LatentState (mean, log_var, the image's header)
on /perception/latent.
""")


class ConfigError(ValueError):
    pass


def weights_file(weights_path: str) -> Path:
    """The weights file to load; raises ConfigError with a clear message otherwise."""
    from vae_encoder_node.encoder import DEFAULT_WEIGHTS

    path = Path(weights_path) if weights_path else DEFAULT_WEIGHTS
    if not path.is_file():
        raise ConfigError(f"weights_path {str(path)!r} is not a file (train one with vae_train)")
    return path


def _make_node():
    import torch
    from rclpy.node import Node
    from sensor_msgs.msg import Image

    from msg_defs.msg import LatentState
    from vae_encoder_node.encoder import LatentEncoder
    from vae_encoder_node.image_conversion import ImageRejected, to_model_input
    from panda_common.topics import CAMERA_IMAGE, LATENT_STATE, qos_for

    class VAEEncoderNode(Node):
        def __init__(self) -> None:
            super().__init__("vae_encoder")
            params = SCHEMA.declare(self)
            threads, self.allow_conversion = params.num_threads, params.allow_conversion
            path = weights_file(params.weights_path)
            torch.set_num_threads(threads)
            self.encoder = LatentEncoder(path)
            self.published = 0
            self.rejected = 0
            self._converted_kinds: set[tuple] = set()
            self.pub = self.create_publisher(LatentState, LATENT_STATE.name, qos_for(LATENT_STATE))
            self.create_subscription(Image, CAMERA_IMAGE.name, self.on_image, qos_for(CAMERA_IMAGE))
            self.get_logger().info(
                f"encoding {CAMERA_IMAGE.name} -> {LATENT_STATE.name} with {path.name} "
                f"(latent {self.encoder.latent_dim}, {threads} thread(s))")

        def _reject(self, msg: Image, reason: str) -> None:
            self.rejected += 1
            self.get_logger().error(
                f"rejected image {msg.width}x{msg.height} {msg.encoding!r} "
                f"(stamp {msg.header.stamp.sec}.{msg.header.stamp.nanosec:09d}): {reason} "
                f"[{self.rejected} rejected so far]")

        def on_image(self, msg: Image) -> None:
            size = self.encoder.image_size
            if not self.allow_conversion and (msg.width, msg.height, msg.encoding) != (size, size, "rgb8"):
                self._reject(msg, f"expected {size}x{size} rgb8 and allow_conversion is false")
                return
            try:
                image, converted = to_model_input(msg.width, msg.height, msg.encoding, msg.step,
                                                  bytes(msg.data), bool(msg.is_bigendian), size)
            except ImageRejected as e:
                self._reject(msg, str(e))
                return
            if converted and (kind := (msg.width, msg.height, msg.encoding)) not in self._converted_kinds:
                self._converted_kinds.add(kind)
                self.get_logger().warning(f"converting {msg.width}x{msg.height} {msg.encoding} images "
                                          f"to {size}x{size} rgb8")
            mean, log_var = self.encoder.encode(image)
            out = LatentState()
            out.header = msg.header
            out.mean = mean.tolist()
            out.log_var = log_var.tolist()
            self.pub.publish(out)
            self.published += 1

    return VAEEncoderNode


def main(argv: list[str] | None = None) -> int:
    from panda_common.node_runner import run_node

    def on_exit(node: Any) -> None:
        print(f"[vae_encoder] published {node.published} latents, rejected {node.rejected} images", flush=True)

    return run_node("vae_encoder", USAGE, argv, lambda: _make_node()(),
                    config_errors=(ConfigError, ParameterError, FileNotFoundError), on_exit=on_exit)

if __name__ == "__main__":
    sys.exit(main())
