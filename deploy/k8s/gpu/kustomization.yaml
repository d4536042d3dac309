# GPU nodes: the same daemon, one NVIDIA GPU per pod (NVIDIA device plugin),
# the image with the Vulkan loader (deploy/docker/build.sh --gpu), scheduled
# onto GPU nodes and tolerating their taint.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../base
images:
  - name: calor
    newName: calor
    newTag: gpu
patches:
  - target:
      kind: StatefulSet
      name: calor
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/resources/limits/nvidia.com~1gpu
        value: 1
      - op: add
        path: /spec/template/spec/containers/0/env/-
        value:
          name: NVIDIA_DRIVER_CAPABILITIES
          value: compute,graphics
      - op: add
        path: /spec/template/spec/tolerations
        value:
          - key: nvidia.com/gpu
            operator: Exists
            effect: NoSchedule
      - op: add
        path: /spec/template/spec/nodeSelector
        value:
          nvidia.com/gpu.present: "true"
