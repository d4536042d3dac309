# A daemon holds coupled runs in memory: voluntary evictions (node drains)
# wait until the operator has let its runs finish or moved them, rather than
# interrupting them. The state is saved on any stop, so a forced one loses
# nothing but the time to restart.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: calor
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: calor
