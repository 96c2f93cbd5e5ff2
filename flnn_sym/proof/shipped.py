"""SHA-256 of each proof entry shipped in ``flnn_sym/proof/proved/``.

Written by ``python tools/ship.py`` together with the entries; a shipped entry is
read only when its bytes have the digest listed here (:mod:`flnn_sym.proof.seal`).
"""

__all__ = ["DIGESTS"]

DIGESTS = {
    "eps-53fcfd8c519757d208ff7cef-4b962fd8484f.json":
        "55efd3defee9195e71211d94b6ff00aa910ac9d8ff8b52a36c0c82ca2ebb2179",
    "eps-53fcfd8c519757d208ff7cef-6967e49da754.json":
        "5d09f02c8c08db95bd558afe8036cc585b3c78a6c249d5f2741067d5f13df5e4",
    "eps-53fcfd8c519757d208ff7cef-b03a3fe5833f.json":
        "22182ae91f2eb66c566b54554e336659c6401ba7246acb29dfc771eab7abe4a6",
    "eps-f99115b9a0e9ce18a7302297-a46219473be7.json":
        "f41354cb4ca867c0fc014dc785791a42801b0f6fe924d781ccc56874b283febd",
    "sups-36781b3a9750a4cd6e6537f1dbdfa3d7.json":
        "36b4db2a63a4d563e8756eb60554120221e17780552c301daeabf7a2bd4e859f",
    "sups-914af99b01b3da97513df14fca38351e.json":
        "7b352448337b73a392fde94a43272b33c2a00e8a90421e0685ac72440214101e",
}
"""Entry file name to the SHA-256 (hex) of its bytes."""
